// Implementation of cgtool's HDF5 layer (h5io.hpp).
#include "h5io.hpp"

#include "errors.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>

namespace tumbler::cg::h5io {

namespace {

herr_t collect(unsigned, const H5E_error2_t* e, void* out) {
  auto* msgs = static_cast<std::vector<std::string>*>(out);
  msgs->push_back(std::string(e->func_name ? e->func_name : "?") + "(): " + (e->desc ? e->desc : ""));
  return 0;
}

// Splits fixed-length string storage into strings, dropping NUL padding.
std::vector<std::string> split_fixed(const std::vector<char>& buf, std::size_t size, std::size_t n) {
  std::vector<std::string> out(n);
  for (std::size_t k = 0; k < n; ++k) {
    const char* p = buf.data() + k * size;
    std::size_t len = size;
    while (len > 0 && p[len - 1] == '\0') --len;
    out[k].assign(p, len);
  }
  return out;
}

hsize_t npoints(hid_t space) {
  hssize_t n = H5Sget_simple_extent_npoints(space);
  return n < 0 ? 0 : static_cast<hsize_t>(n);
}

// Reads strings (fixed or variable length) with reader `rd(memtype, buffer)`.
template <class Read>
bool read_strings_of(hid_t ftype, hid_t space, std::size_t n, Read rd, std::vector<std::string>& out) {
  if (H5Tget_class(ftype) != H5T_STRING) return false;
  if (H5Tis_variable_str(ftype) > 0) {
    TypeH mt(H5Tcopy(H5T_C_S1));
    H5Tset_size(mt.get(), H5T_VARIABLE);
    std::vector<char*> ptrs(n, nullptr);
    if (n > 0 && !rd(mt.get(), ptrs.data())) return false;
    out.assign(n, "");
    for (std::size_t k = 0; k < n; ++k) out[k] = ptrs[k] ? ptrs[k] : "";
    if (n > 0) H5Dvlen_reclaim(mt.get(), space, H5P_DEFAULT, ptrs.data());
    return true;
  }
  std::size_t size = H5Tget_size(ftype);
  TypeH mt(H5Tcopy(ftype));
  std::vector<char> buf(std::max<std::size_t>(n * size, 1));
  if (n > 0 && !rd(mt.get(), buf.data())) return false;
  out = split_fixed(buf, size, n);
  return true;
}

TypeH string_type(std::size_t size) {
  TypeH t(H5Tcopy(H5T_C_S1));
  H5Tset_size(t.get(), std::max<std::size_t>(size, 1));
  H5Tset_strpad(t.get(), H5T_STR_NULLPAD);
  H5Tset_cset(t.get(), H5T_CSET_UTF8);
  return t;
}

}  // namespace

void silence_errors() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

std::string stack_message() {
  std::vector<std::string> msgs;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, collect, &msgs);
  H5Eclear2(H5E_DEFAULT);
  if (msgs.empty()) return "no HDF5 error details";
  return msgs.size() == 1 ? msgs[0] : msgs.front() + " ... " + msgs.back();
}

// ---- Reader --------------------------------------------------------------------------------

Reader::Reader(const std::string& path) : path_(path) {
  silence_errors();
  if (!std::filesystem::exists(path)) throw InputError("trajectory file '" + path + "' does not exist");
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    throw InputError("'" + path + "' is not an HDF5 file (or is truncated before its superblock)");
  }
  f_ = FileH(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT));
  if (!f_.valid()) throw InputError("cannot open '" + path + "' as HDF5: " + stack_message());
}

void Reader::fail(const std::string& object, const std::string& what) const {
  throw InputError("trajectory '" + path_ + "': cannot " + what + " '" + object + "': " + stack_message());
}

bool Reader::exists(const std::string& object) const {
  if (object == "/") return true;
  std::string sofar;
  std::size_t pos = 1;
  while (pos <= object.size()) {
    std::size_t next = object.find('/', pos);
    if (next == std::string::npos) next = object.size();
    // Appended piece by piece: a chained operator+ trips GCC 12's false -Wrestrict.
    sofar += '/';
    sofar.append(object, pos, next - pos);
    htri_t r = H5Lexists(f_.get(), sofar.c_str(), H5P_DEFAULT);
    if (r <= 0) {
      H5Eclear2(H5E_DEFAULT);
      return false;
    }
    pos = next + 1;
  }
  return true;
}

bool Reader::has_attr(const std::string& object, const std::string& name) const {
  if (!exists(object)) return false;
  htri_t r = H5Aexists_by_name(f_.get(), object.c_str(), name.c_str(), H5P_DEFAULT);
  H5Eclear2(H5E_DEFAULT);
  return r > 0;
}

namespace {
template <class T>
std::vector<T> read_attr_numeric(hid_t file, const std::string& obj, const std::string& name, hid_t mtype,
                                 bool& ok) {
  AttrH a(H5Aopen_by_name(file, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT));
  ok = a.valid();
  if (!ok) return {};
  TypeH ft(H5Aget_type(a.get()));
  H5T_class_t cls = H5Tget_class(ft.get());
  if (cls != H5T_INTEGER && cls != H5T_FLOAT) {
    ok = false;
    return {};
  }
  SpaceH s(H5Aget_space(a.get()));
  std::vector<T> out(npoints(s.get()));
  if (!out.empty() && H5Aread(a.get(), mtype, out.data()) < 0) ok = false;
  return out;
}
}  // namespace

std::vector<double> Reader::attr_f64(const std::string& object, const std::string& name) const {
  bool ok = false;
  auto v = read_attr_numeric<double>(f_.get(), object, name, H5T_NATIVE_DOUBLE, ok);
  if (!ok) fail(object + "@" + name, "read numeric attribute");
  return v;
}

std::vector<std::int64_t> Reader::attr_i64(const std::string& object, const std::string& name) const {
  bool ok = false;
  auto v = read_attr_numeric<std::int64_t>(f_.get(), object, name, H5T_NATIVE_INT64, ok);
  if (!ok) fail(object + "@" + name, "read integer attribute");
  return v;
}

std::vector<std::string> Reader::attr_strings(const std::string& object, const std::string& name) const {
  AttrH a(H5Aopen_by_name(f_.get(), object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT));
  if (!a.valid()) fail(object + "@" + name, "open attribute");
  TypeH ft(H5Aget_type(a.get()));
  SpaceH s(H5Aget_space(a.get()));
  std::vector<std::string> out;
  auto rd = [&](hid_t mt, void* buf) { return H5Aread(a.get(), mt, buf) >= 0; };
  if (!read_strings_of(ft.get(), s.get(), npoints(s.get()), rd, out)) fail(object + "@" + name, "read string attribute");
  return out;
}

std::string Reader::attr_string(const std::string& object, const std::string& name) const {
  auto v = attr_strings(object, name);
  if (v.size() != 1) fail(object + "@" + name, "read one string from");
  return v[0];
}

std::size_t Reader::element_size(const std::string& dataset) const {
  DsetH d(H5Dopen2(f_.get(), dataset.c_str(), H5P_DEFAULT));
  if (!d.valid()) fail(dataset, "open dataset");
  TypeH t(H5Dget_type(d.get()));
  return t.valid() ? H5Tget_size(t.get()) : 0;
}

std::vector<hsize_t> Reader::dims(const std::string& dataset) const {
  DsetH d(H5Dopen2(f_.get(), dataset.c_str(), H5P_DEFAULT));
  if (!d.valid()) fail(dataset, "open dataset");
  SpaceH s(H5Dget_space(d.get()));
  int rank = H5Sget_simple_extent_ndims(s.get());
  std::vector<hsize_t> out(std::max(rank, 0));
  if (rank > 0) H5Sget_simple_extent_dims(s.get(), out.data(), nullptr);
  return out;
}

namespace {
template <class T>
std::vector<T> read_all(hid_t file, const std::string& name, hid_t mtype, bool& ok) {
  DsetH d(H5Dopen2(file, name.c_str(), H5P_DEFAULT));
  ok = d.valid();
  if (!ok) return {};
  SpaceH s(H5Dget_space(d.get()));
  std::vector<T> out(npoints(s.get()));
  if (!out.empty() && H5Dread(d.get(), mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) ok = false;
  return out;
}
}  // namespace

std::vector<double> Reader::read_f64(const std::string& dataset) const {
  bool ok = false;
  auto v = read_all<double>(f_.get(), dataset, H5T_NATIVE_DOUBLE, ok);
  if (!ok) fail(dataset, "read dataset");
  return v;
}

std::vector<std::int64_t> Reader::read_i64(const std::string& dataset) const {
  bool ok = false;
  auto v = read_all<std::int64_t>(f_.get(), dataset, H5T_NATIVE_INT64, ok);
  if (!ok) fail(dataset, "read dataset");
  return v;
}

std::vector<std::string> Reader::read_strings(const std::string& dataset) const {
  DsetH d(H5Dopen2(f_.get(), dataset.c_str(), H5P_DEFAULT));
  if (!d.valid()) fail(dataset, "open dataset");
  TypeH ft(H5Dget_type(d.get()));
  SpaceH s(H5Dget_space(d.get()));
  std::vector<std::string> out;
  auto rd = [&](hid_t mt, void* buf) { return H5Dread(d.get(), mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf) >= 0; };
  if (!read_strings_of(ft.get(), s.get(), npoints(s.get()), rd, out)) fail(dataset, "read strings from");
  return out;
}

Reader::Series Reader::series(const std::string& dataset) const {
  Series s;
  s.file_ = path_;
  s.name_ = dataset;
  // A chunk cache of 16 MiB: a contact-row chunk of 131072 rows x 3 doubles is 3 MiB, a chunk of
  // per-particle values about 2 MiB (files before 2026-12-14: 384 KiB and one frame).
  PlistH dapl(H5Pcreate(H5P_DATASET_ACCESS));
  H5Pset_chunk_cache(dapl.get(), 521, 16u << 20, 1.0);
  s.d_ = DsetH(H5Dopen2(f_.get(), dataset.c_str(), dapl.get()));
  if (!s.d_.valid()) fail(dataset, "open dataset");
  s.dims_ = dims(dataset);
  if (s.dims_.empty()) fail(dataset, "use as a per-frame series (it is a scalar)");
  PlistH dcpl(H5Dget_create_plist(s.d_.get()));
  if (H5Pget_layout(dcpl.get()) == H5D_CHUNKED) {
    std::vector<hsize_t> c(s.dims_.size());
    H5Pget_chunk(dcpl.get(), static_cast<int>(c.size()), c.data());
    s.chunk0_ = c[0];
    // The scale-offset filter alone, D-scale, on little-endian float64 (its parameters: scale
    // type, decimals, values per chunk, class 1 = float, size, sign, order 0 = little endian,
    // whether a fill value is defined).
    unsigned flags = 0, cd[20] = {};
    std::size_t n_cd = 20;
    if (H5Pget_nfilters(dcpl.get()) == 1 &&
        H5Pget_filter2(dcpl.get(), 0, &flags, &n_cd, cd, 0, nullptr, nullptr) == H5Z_FILTER_SCALEOFFSET && n_cd >= 8 &&
        cd[0] == H5Z_SO_FLOAT_DSCALE && cd[3] == 1 && cd[4] == 8 && cd[6] == 0 &&
        H5Pget_fill_value(dcpl.get(), H5T_NATIVE_DOUBLE, &s.so_.fill) >= 0) {
      s.so_.decimals = static_cast<int>(cd[1]);
      s.so_.elements = cd[2];
      s.so_.fill_defined = cd[7] == 1;
    }
    H5Eclear2(H5E_DEFAULT);
  }
  return s;
}

const double* Reader::Series::decoded_chunk(hsize_t c) const {
  if (c == decoded_index_) return decoded_.data();
  decoded_index_ = ~hsize_t{0};
  const std::size_t n = so_.elements;
  decoded_.resize(n);
  hsize_t offset[8] = {};
  offset[0] = c * chunk0_;
  hsize_t bytes = 0;
  std::uint32_t mask = 0;
  constexpr std::size_t kHeader = 21;
  bool ok = dims_.size() <= 8 && H5Dget_chunk_storage_size(d_.get(), offset, &bytes) >= 0 && bytes >= kHeader;
  if (ok) {
    raw_.resize(bytes);
    ok = H5Dread_chunk(d_.get(), H5P_DEFAULT, offset, &mask, raw_.data()) >= 0 && mask == 0;
  }
  std::uint32_t minbits = 0;
  double min = 0;
  if (ok) {
    for (int k = 0; k < 4; ++k) minbits |= static_cast<std::uint32_t>(raw_[static_cast<std::size_t>(k)]) << (8 * k);
    std::uint64_t bits = 0;
    for (int k = 0; k < 8; ++k) bits |= static_cast<std::uint64_t>(raw_[5 + static_cast<std::size_t>(k)]) << (8 * k);
    std::memcpy(&min, &bits, sizeof min);
    const std::size_t need = minbits == 64 ? 8 * n : (n * minbits + 7) / 8;
    ok = raw_[4] == 8 && (minbits <= 56 || minbits == 64) && bytes >= kHeader + need;
  }
  if (!ok) {  // anything else (a chunk not yet written, an unusual encoding): the library decodes
    H5Eclear2(H5E_DEFAULT);
    const hsize_t first = c * chunk0_, count = std::min(chunk0_, size() - first);
    read_raw(first, count, 1, H5T_NATIVE_DOUBLE, decoded_.data());  // read_raw: the library's own decoder
  } else if (minbits == 64) {
    std::memcpy(decoded_.data(), raw_.data() + kHeader, 8 * n);
  } else {
    const double scale = std::pow(10.0, static_cast<double>(so_.decimals));
    const std::uint64_t all_ones = (std::uint64_t{1} << minbits) - 1;
    const unsigned char* p = raw_.data() + kHeader;
    std::uint64_t acc = 0;
    std::uint32_t have = 0;
    for (std::size_t i = 0; i < n; ++i) {
      while (have < minbits) acc = (acc << 8) | *p++, have += 8;
      const std::uint64_t q = minbits == 0 ? 0 : (acc >> (have - minbits)) & all_ones;
      have -= minbits;
      decoded_[i] = so_.fill_defined && q == all_ones ? so_.fill
                                                      : static_cast<double>(static_cast<long long>(q)) / scale + min;
    }
  }
  decoded_index_ = c;
  return decoded_.data();
}

void Reader::Series::read_decoded(hsize_t first, hsize_t count, hsize_t stride, double* out) const {
  const hsize_t rec = record_elements();
  for (hsize_t k = 0; k < count; ++k) {
    const hsize_t r = first + k * stride, c = r / chunk0_;
    const double* v = decoded_chunk(c) + (r - c * chunk0_) * rec;
    std::copy(v, v + rec, out + k * rec);
  }
}

hsize_t Reader::Series::record_elements() const {
  hsize_t n = 1;
  for (std::size_t k = 1; k < dims_.size(); ++k) n *= dims_[k];
  return n;
}

void Reader::Series::read_raw(hsize_t first, hsize_t count, hsize_t stride, hid_t mtype, void* out) const {
  if (count == 0) return;
  if (stride == 0 || first + (count - 1) * stride >= size())
    throw InputError("trajectory '" + file_ + "': records " + std::to_string(first) + ".. of '" + name_ +
                     "' requested beyond its " + std::to_string(size()) + " records");
  SpaceH fs(H5Dget_space(d_.get()));
  std::vector<hsize_t> start(dims_.size(), 0), str(dims_.size(), 1), cnt = dims_;
  start[0] = first;
  str[0] = stride;
  cnt[0] = count;
  SpaceH ms(H5Screate_simple(static_cast<int>(cnt.size()), cnt.data(), nullptr));
  if (H5Sselect_hyperslab(fs.get(), H5S_SELECT_SET, start.data(), str.data(), cnt.data(), nullptr) < 0 ||
      H5Dread(d_.get(), mtype, ms.get(), fs.get(), H5P_DEFAULT, out) < 0)
    throw InputError("trajectory '" + file_ + "': cannot read records " + std::to_string(first) + ".." +
                     std::to_string(first + (count - 1) * stride) + " of '" + name_ + "' (truncated file?): " +
                     stack_message());
}

void Reader::Series::read(hsize_t first, hsize_t count, hsize_t stride, double* out) const {
  if (so_.decimals >= 0 && count > 0 && stride > 0 && first + (count - 1) * stride < size())
    read_decoded(first, count, stride, out);
  else
    read_raw(first, count, stride, H5T_NATIVE_DOUBLE, out);  // (its own message for a bad range)
}
void Reader::Series::read(hsize_t first, hsize_t count, hsize_t stride, std::int64_t* out) const {
  read_raw(first, count, stride, H5T_NATIVE_INT64, out);
}
void Reader::Series::read(hsize_t first, hsize_t count, hsize_t stride, std::int32_t* out) const {
  read_raw(first, count, stride, H5T_NATIVE_INT32, out);
}

bool Reader::Series::chunks_readable(hsize_t first, hsize_t count) const {
  if (count == 0) return true;
  if (first + count > size()) return false;
  const std::size_t rank = dims_.size();
  SpaceH fs(H5Dget_space(d_.get()));
  // Fixed-size arrays (rank <= 8 in this schema; GCC 12 warns falsely on small vectors here).
  if (rank > 8) return false;
  hsize_t offset[8] = {}, one[8] = {1, 1, 1, 1, 1, 1, 1, 1};
  SpaceH ms(H5Screate_simple(static_cast<int>(rank), one, nullptr));
  TypeH t(H5Dget_type(d_.get()));
  std::vector<unsigned char> buf(H5Tget_size(t.get()) + 8);
  const hsize_t per = chunk0_ > 0 ? chunk0_ : size();
  const hsize_t last = first + count - 1;
  for (hsize_t c = first / per; c <= last / per; ++c) {
    bool ok = true;
    if (chunk0_ > 0) {
      offset[0] = c * per;
      hsize_t bytes = 0;
      ok = H5Dget_chunk_storage_size(d_.get(), offset, &bytes) >= 0 && bytes > 0;
    }
    offset[0] = std::max(first, c * per);
    ok = ok && H5Sselect_hyperslab(fs.get(), H5S_SELECT_SET, offset, nullptr, one, nullptr) >= 0 &&
         H5Dread(d_.get(), t.get(), ms.get(), fs.get(), H5P_DEFAULT, buf.data()) >= 0;
    if (!ok) {
      H5Eclear2(H5E_DEFAULT);
      return false;
    }
  }
  return true;
}

// ---- Writer --------------------------------------------------------------------------------

Writer::Writer(const std::string& path) : path_(path) {
  silence_errors();
  f_ = FileH(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
  if (!f_.valid()) throw Error("cannot create '" + path + "': " + stack_message());
}

void Writer::close() {
  if (!f_.valid()) return;
  if (H5Fclose(f_.release()) < 0) fail("/", "close");
}

void Writer::fail(const std::string& object, const std::string& what) const {
  throw Error("cannot " + what + " '" + object + "' in '" + path_ + "': " + stack_message());
}

void Writer::group(const std::string& path) {
  std::size_t pos = 1;
  while (pos <= path.size()) {
    std::size_t next = path.find('/', pos);
    if (next == std::string::npos) next = path.size();
    const std::string sofar = path.substr(0, next);
    if (H5Lexists(f_.get(), sofar.c_str(), H5P_DEFAULT) <= 0) {
      GroupH g(H5Gcreate2(f_.get(), sofar.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
      if (!g.valid()) fail(sofar, "create group");
    }
    pos = next + 1;
  }
}

void Writer::write_raw(const std::string& dataset, hid_t ftype, hid_t mtype, const void* data,
                       const std::vector<hsize_t>& dims) {
  const std::size_t slash = dataset.rfind('/');
  if (slash > 0) group(dataset.substr(0, slash));
  SpaceH s(dims.empty() ? H5Screate(H5S_SCALAR) : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr));
  DsetH d(H5Dcreate2(f_.get(), dataset.c_str(), ftype, s.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  if (!d.valid()) fail(dataset, "create dataset");
  hsize_t n = 1;
  for (hsize_t x : dims) n *= x;
  if (n > 0 && H5Dwrite(d.get(), mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0) fail(dataset, "write");
}

void Writer::write(const std::string& dataset, const double* data, const std::vector<hsize_t>& dims) {
  write_raw(dataset, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, data, dims);
}
void Writer::write(const std::string& dataset, const std::int32_t* data, const std::vector<hsize_t>& dims) {
  write_raw(dataset, H5T_STD_I32LE, H5T_NATIVE_INT32, data, dims);
}
void Writer::write(const std::string& dataset, const std::int64_t* data, const std::vector<hsize_t>& dims) {
  write_raw(dataset, H5T_STD_I64LE, H5T_NATIVE_INT64, data, dims);
}
void Writer::write(const std::string& dataset, const std::string& text) {
  TypeH t = string_type(text.size());
  std::vector<char> buf(std::max<std::size_t>(text.size(), 1), '\0');
  std::copy(text.begin(), text.end(), buf.begin());
  write_raw(dataset, t.get(), t.get(), buf.data(), {});
}

void Writer::write(const std::string& dataset, const std::vector<std::string>& texts) {
  std::size_t size = 1;
  for (const auto& t : texts) size = std::max(size, t.size());
  TypeH t = string_type(size);
  std::vector<char> buf(std::max<std::size_t>(size * texts.size(), 1), '\0');
  for (std::size_t k = 0; k < texts.size(); ++k) std::copy(texts[k].begin(), texts[k].end(), buf.begin() + k * size);
  write_raw(dataset, t.get(), t.get(), buf.data(), {texts.size()});
}

void Writer::attr_raw(const std::string& object, const std::string& name, hid_t ftype, hid_t mtype,
                      const void* data, hsize_t n, bool scalar) {
  if (object != "/") group(object);
  if (H5Aexists_by_name(f_.get(), object.c_str(), name.c_str(), H5P_DEFAULT) > 0)
    H5Adelete_by_name(f_.get(), object.c_str(), name.c_str(), H5P_DEFAULT);
  SpaceH s(scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr));
  AttrH a(H5Acreate_by_name(f_.get(), object.c_str(), name.c_str(), ftype, s.get(), H5P_DEFAULT, H5P_DEFAULT,
                            H5P_DEFAULT));
  if (!a.valid() || H5Awrite(a.get(), mtype, data) < 0) fail(object + "@" + name, "write attribute");
}

void Writer::attr(const std::string& object, const std::string& name, const std::vector<double>& v) {
  attr_raw(object, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, v.data(), v.size(), v.size() == 1);
}
void Writer::attr(const std::string& object, const std::string& name, const std::vector<std::int32_t>& v) {
  attr_raw(object, name, H5T_STD_I32LE, H5T_NATIVE_INT32, v.data(), v.size(), v.size() == 1);
}
void Writer::attr(const std::string& object, const std::string& name, const std::string& v) {
  TypeH t = string_type(v.size());
  std::vector<char> buf(std::max<std::size_t>(v.size(), 1), '\0');
  std::copy(v.begin(), v.end(), buf.begin());
  attr_raw(object, name, t.get(), t.get(), buf.data(), 1, true);
}

void Writer::attr(const std::string& object, const std::string& name, const std::vector<std::string>& v) {
  std::size_t size = 1;
  for (const auto& t : v) size = std::max(size, t.size());
  TypeH t = string_type(size);
  std::vector<char> buf(std::max<std::size_t>(size * v.size(), 1), '\0');
  for (std::size_t k = 0; k < v.size(); ++k) std::copy(v[k].begin(), v[k].end(), buf.begin() + k * size);
  attr_raw(object, name, t.get(), t.get(), buf.data(), v.size(), false);
}

}  // namespace tumbler::cg::h5io
