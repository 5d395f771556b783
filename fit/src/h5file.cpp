// Implementation of the fit's HDF5 layer (h5file.hpp).
#include "h5file.hpp"

#include <algorithm>

namespace tumbler::fit::h5file {

namespace {

using Space = Handle<H5Sclose>;
using Type = Handle<H5Tclose>;
using Plist = Handle<H5Pclose>;
using Obj = Handle<H5Oclose>;
using Dset = Handle<H5Dclose>;
using Attr = Handle<H5Aclose>;

// The innermost description on the HDF5 error stack, then the stack is cleared.
std::string stack_text() {
  std::string msg;
  auto walk = [](unsigned, const H5E_error2_t* e, void* out) -> herr_t {
    auto* s = static_cast<std::string*>(out);
    if (s->empty() && e->desc) *s = e->desc;
    return 0;
  };
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, walk, &msg);
  H5Eclear2(H5E_DEFAULT);
  return msg.empty() ? "no HDF5 details" : msg;
}

Space simple_space(const std::vector<hsize_t>& dims) {
  Space s(dims.empty() ? H5Screate(H5S_SCALAR)
                       : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr));
  if (!s.valid()) throw Error("HDF5: cannot make a dataspace: " + stack_text());
  return s;
}

Type utf8_type(std::size_t size) {
  Type t(H5Tcopy(H5T_C_S1));
  H5Tset_size(t.get(), std::max<std::size_t>(size, 1));
  H5Tset_strpad(t.get(), H5T_STR_NULLPAD);
  H5Tset_cset(t.get(), H5T_CSET_UTF8);
  return t;
}

std::size_t product(const std::vector<hsize_t>& d) {
  std::size_t n = 1;
  for (hsize_t x : d) n *= static_cast<std::size_t>(x);
  return n;
}

}  // namespace

void File::fail(const std::string& what) const { throw Error(name_ + ": " + what); }

File File::open_read(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  Plist fapl(H5Pcreate(H5P_FILE_ACCESS));
  H5Pset_file_locking(fapl.get(), false, true);  // read-only use; never block on a writer's lock
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    throw Error(path + ": cannot open as an HDF5 file (missing, unreadable or not HDF5)");
  }
  hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get());
  if (id < 0) throw Error(path + ": cannot open: " + stack_text());
  return File(id, path);
}

File File::create(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  hid_t id = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (id < 0) throw Error(path + ": cannot create: " + stack_text());
  return File(id, path);
}

void File::close() {
  hid_t id = id_.get();
  if (id < 0) return;
  H5Fflush(id, H5F_SCOPE_GLOBAL);
  id_.reset();
}

bool File::exists(const std::string& path) const {
  if (path == "/" || path.empty()) return true;
  std::size_t pos = 0;
  while (true) {
    pos = path.find('/', pos + 1);
    const std::string prefix = path.substr(0, pos);
    const htri_t e = H5Lexists(id_.get(), prefix.c_str(), H5P_DEFAULT);
    if (e <= 0) {
      H5Eclear2(H5E_DEFAULT);
      return false;
    }
    if (pos == std::string::npos) return true;
  }
}

bool File::has_attr(const std::string& object, const std::string& attr) const {
  if (!exists(object)) return false;
  const htri_t e = H5Aexists_by_name(id_.get(), object.c_str(), attr.c_str(), H5P_DEFAULT);
  H5Eclear2(H5E_DEFAULT);
  return e > 0;
}

std::vector<std::string> File::children(const std::string& group) const {
  std::vector<std::string> names;
  if (!exists(group)) fail("missing group '" + group + "'");
  auto visit = [](hid_t, const char* name, const H5L_info_t*, void* out) -> herr_t {
    static_cast<std::vector<std::string>*>(out)->push_back(name);
    return 0;
  };
  if (H5Literate_by_name(id_.get(), group.c_str(), H5_INDEX_NAME, H5_ITER_INC, nullptr, visit, &names,
                          H5P_DEFAULT) < 0)
    fail("cannot list group '" + group + "': " + stack_text());
  return names;
}

std::vector<hsize_t> File::dataset_dims(const std::string& path) const {
  if (!exists(path)) fail("missing dataset '" + path + "'");
  Dset d(H5Dopen2(id_.get(), path.c_str(), H5P_DEFAULT));
  if (!d.valid()) fail("'" + path + "' is not a dataset: " + stack_text());
  Space s(H5Dget_space(d.get()));
  const int rank = H5Sget_simple_extent_ndims(s.get());
  std::vector<hsize_t> dims(static_cast<std::size_t>(std::max(rank, 0)));
  if (rank > 0) H5Sget_simple_extent_dims(s.get(), dims.data(), nullptr);
  return dims;
}

void File::read_raw(const std::string& path, hid_t mem_type, void* out, std::size_t n) const {
  Dset d(H5Dopen2(id_.get(), path.c_str(), H5P_DEFAULT));
  if (!d.valid()) fail("cannot open dataset '" + path + "': " + stack_text());
  Type ft(H5Dget_type(d.get()));
  const H5T_class_t cls = H5Tget_class(ft.get());
  if (cls != H5T_FLOAT && cls != H5T_INTEGER) fail("dataset '" + path + "' is not numeric");
  if (n > 0 && H5Dread(d.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out) < 0)
    fail("cannot read dataset '" + path + "': " + stack_text());
}

Array<double> File::read_f64(const std::string& path) const {
  Array<double> a;
  a.dims = dataset_dims(path);
  a.values.resize(product(a.dims));
  read_raw(path, H5T_NATIVE_DOUBLE, a.values.data(), a.values.size());
  return a;
}

Array<std::int32_t> File::read_i32(const std::string& path) const {
  Array<std::int32_t> a;
  a.dims = dataset_dims(path);
  a.values.resize(product(a.dims));
  read_raw(path, H5T_NATIVE_INT32, a.values.data(), a.values.size());
  return a;
}

std::size_t File::attr_size(const std::string& object, const std::string& attr) const {
  if (!has_attr(object, attr)) fail("missing attribute '" + object + "@" + attr + "'");
  Attr a(H5Aopen_by_name(id_.get(), object.c_str(), attr.c_str(), H5P_DEFAULT, H5P_DEFAULT));
  if (!a.valid()) fail("cannot open attribute '" + object + "@" + attr + "': " + stack_text());
  Space s(H5Aget_space(a.get()));
  const hssize_t n = H5Sget_simple_extent_npoints(s.get());
  return n < 0 ? 0 : static_cast<std::size_t>(n);
}

void File::read_attr_raw(const std::string& object, const std::string& attr, hid_t mem_type, void* out) const {
  Attr a(H5Aopen_by_name(id_.get(), object.c_str(), attr.c_str(), H5P_DEFAULT, H5P_DEFAULT));
  Type ft(H5Aget_type(a.get()));
  const H5T_class_t cls = H5Tget_class(ft.get());
  if (cls != H5T_FLOAT && cls != H5T_INTEGER) fail("attribute '" + object + "@" + attr + "' is not numeric");
  if (H5Aread(a.get(), mem_type, out) < 0)
    fail("cannot read attribute '" + object + "@" + attr + "': " + stack_text());
}

std::vector<double> File::attr_f64(const std::string& object, const std::string& attr) const {
  std::vector<double> v(attr_size(object, attr));
  read_attr_raw(object, attr, H5T_NATIVE_DOUBLE, v.data());
  return v;
}

std::vector<std::int32_t> File::attr_i32(const std::string& object, const std::string& attr) const {
  std::vector<std::int32_t> v(attr_size(object, attr));
  read_attr_raw(object, attr, H5T_NATIVE_INT32, v.data());
  return v;
}

std::string File::attr_string(const std::string& object, const std::string& attr) const {
  attr_size(object, attr);  // existence check with a clear message
  Attr a(H5Aopen_by_name(id_.get(), object.c_str(), attr.c_str(), H5P_DEFAULT, H5P_DEFAULT));
  Type ft(H5Aget_type(a.get()));
  if (H5Tget_class(ft.get()) != H5T_STRING) fail("attribute '" + object + "@" + attr + "' is not a string");
  if (H5Tis_variable_str(ft.get()) > 0) {
    char* s = nullptr;
    Type mt(H5Tcopy(H5T_C_S1));
    H5Tset_size(mt.get(), H5T_VARIABLE);
    H5Tset_cset(mt.get(), H5Tget_cset(ft.get()));  // HDF5 does not convert between ASCII and UTF-8
    if (H5Aread(a.get(), mt.get(), &s) < 0) fail("cannot read attribute '" + object + "@" + attr + "'");
    std::string out = s ? s : "";
    H5free_memory(s);
    return out;
  }
  const std::size_t size = H5Tget_size(ft.get());
  std::vector<char> buf(size + 1, '\0');
  Type mt(H5Tcopy(ft.get()));
  if (H5Aread(a.get(), mt.get(), buf.data()) < 0) fail("cannot read attribute '" + object + "@" + attr + "'");
  return std::string(buf.data());
}

void File::ensure_group(const std::string& path) {
  if (exists(path)) return;
  Plist lcpl(H5Pcreate(H5P_LINK_CREATE));
  H5Pset_create_intermediate_group(lcpl.get(), 1);
  Handle<H5Gclose> g(H5Gcreate2(id_.get(), path.c_str(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT));
  if (!g.valid()) fail("cannot create group '" + path + "': " + stack_text());
}

void File::write_raw(const std::string& path, hid_t file_type, hid_t mem_type, const void* data,
                     const std::vector<hsize_t>& dims) {
  Plist lcpl(H5Pcreate(H5P_LINK_CREATE));
  H5Pset_create_intermediate_group(lcpl.get(), 1);
  Space s = simple_space(dims);
  Dset d(H5Dcreate2(id_.get(), path.c_str(), file_type, s.get(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT));
  if (!d.valid()) fail("cannot create dataset '" + path + "': " + stack_text());
  if (product(dims) > 0 && H5Dwrite(d.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    fail("cannot write dataset '" + path + "': " + stack_text());
}

void File::write(const std::string& path, const std::vector<double>& values, const std::vector<hsize_t>& dims) {
  if (values.size() != product(dims)) fail("write '" + path + "': value count does not match the shape");
  write_raw(path, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, values.data(), dims);
}

void File::write(const std::string& path, const std::vector<std::int32_t>& values,
                 const std::vector<hsize_t>& dims) {
  if (values.size() != product(dims)) fail("write '" + path + "': value count does not match the shape");
  write_raw(path, H5T_STD_I32LE, H5T_NATIVE_INT32, values.data(), dims);
}

void File::write_string(const std::string& path, const std::string& text) {
  Type t = utf8_type(text.size());
  write_raw(path, t.get(), t.get(), text.data(), {});
}

void File::set_attr_raw(const std::string& object, const std::string& attr, hid_t file_type, hid_t mem_type,
                        const void* data, hsize_t n) {
  if (has_attr(object, attr)) H5Adelete_by_name(id_.get(), object.c_str(), attr.c_str(), H5P_DEFAULT);
  Space s = n == 0 ? simple_space({}) : simple_space({n});
  Attr a(H5Acreate_by_name(id_.get(), object.c_str(), attr.c_str(), file_type, s.get(), H5P_DEFAULT,
                           H5P_DEFAULT, H5P_DEFAULT));
  if (!a.valid() || H5Awrite(a.get(), mem_type, data) < 0)
    fail("cannot write attribute '" + object + "@" + attr + "': " + stack_text());
}

void File::set_attr(const std::string& object, const std::string& attr, const std::vector<double>& values) {
  set_attr_raw(object, attr, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, values.data(),
               values.size() == 1 ? 0 : values.size());
}

void File::set_attr(const std::string& object, const std::string& attr, const std::vector<std::int32_t>& values) {
  set_attr_raw(object, attr, H5T_STD_I32LE, H5T_NATIVE_INT32, values.data(),
               values.size() == 1 ? 0 : values.size());
}

void File::set_attr(const std::string& object, const std::string& attr, const std::string& text) {
  Type t = utf8_type(text.size());
  set_attr_raw(object, attr, t.get(), t.get(), text.data(), 0);
}

}  // namespace tumbler::fit::h5file
