// Implementation of the HDF5 RAII layer (h5.hpp): error messages from the HDF5 error stack,
// property lists (no time stamps, so identical runs give identical files; chunk cache sized for a
// few chunks; metadata held until flush for Access::Append), attributes, fixed datasets and
// extendable Series.
#include "h5.hpp"

#include <algorithm>

namespace tumbler::h5 {

namespace {

// Innermost and outermost descriptions of the HDF5 error stack of this thread.
herr_t collect_error(unsigned n, const H5E_error2_t* e, void* out) {
  auto* msgs = static_cast<std::vector<std::string>*>(out);
  std::string s = std::string(e->func_name ? e->func_name : "?") + "(): " + (e->desc ? e->desc : "");
  char minor[160] = "";
  if (H5Eget_msg(e->min_num, nullptr, minor, sizeof minor) > 0 && s.find(minor) == std::string::npos)
    s += std::string(" (") + minor + ")";
  msgs->push_back(s);
  (void)n;
  return 0;
}

std::string error_stack_text() {
  std::vector<std::string> msgs;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, collect_error, &msgs);
  H5Eclear2(H5E_DEFAULT);
  if (msgs.empty()) return "no HDF5 error details";
  if (msgs.size() == 1) return msgs[0];
  return msgs.front() + " ... " + msgs.back();
}

Type string_type(std::size_t size) {
  Type t(H5Tcopy(H5T_C_S1));
  if (t.get() < 0 || H5Tset_size(t.get(), std::max<std::size_t>(size, 1)) < 0 ||
      H5Tset_strpad(t.get(), H5T_STR_NULLPAD) < 0 || H5Tset_cset(t.get(), H5T_CSET_UTF8) < 0)
    throw Error("HDF5: cannot make a string type of size " + std::to_string(size) + ": " + error_stack_text());
  return t;
}

Space make_space(const hsize_t* dims, int rank, const hsize_t* maxdims = nullptr) {
  Space s(rank == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(rank, dims, maxdims));
  if (s.get() < 0) throw Error("HDF5: cannot make a dataspace: " + error_stack_text());
  return s;
}

std::size_t max_length(const std::vector<std::string>& v) {
  std::size_t m = 1;
  for (const auto& s : v) m = std::max(m, s.size());
  return m;
}

// Splits fixed-length string storage into strings, dropping the NUL padding.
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

// Reads all strings of an attribute or dataset (fixed-length or variable-length) given its
// file type, element count and a reader `read(memtype, buffer)`.
template <class Read>
std::vector<std::string> read_string_data(hid_t ftype, std::size_t n, Read read, hid_t space) {
  if (H5Tget_class(ftype) != H5T_STRING) return {};
  if (H5Tis_variable_str(ftype) > 0) {
    Type mt(H5Tcopy(H5T_C_S1));
    H5Tset_size(mt.get(), H5T_VARIABLE);
    std::vector<char*> ptrs(n, nullptr);
    if (n > 0 && !read(mt.get(), ptrs.data())) return {};
    std::vector<std::string> out(n);
    for (std::size_t k = 0; k < n; ++k) out[k] = ptrs[k] ? ptrs[k] : "";
    if (n > 0) H5Dvlen_reclaim(mt.get(), space, H5P_DEFAULT, ptrs.data());
    return out;
  }
  std::size_t size = H5Tget_size(ftype);
  Type mt(H5Tcopy(ftype));
  std::vector<char> buf(std::max<std::size_t>(n * size, 1));
  if (n > 0 && !read(mt.get(), buf.data())) return {};
  return split_fixed(buf, size, n);
}

hsize_t element_count(hid_t space) {
  hssize_t n = H5Sget_simple_extent_npoints(space);
  return n < 0 ? 0 : static_cast<hsize_t>(n);
}

}  // namespace

void silence_errors() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

void fail(const std::string& file, const std::string& object, const std::string& what) {
  const std::string where = object.empty() ? "'" + file + "'" : "'" + object + "' in '" + file + "'";
  throw Error("HDF5: cannot " + what + " " + where + ": " + error_stack_text());
}

// ---- Object --------------------------------------------------------------------------------

Object::Object(hid_t id, herr_t (*close)(hid_t), std::string file, std::string path)
    : id_(id), close_(close), file_(std::move(file)), path_(std::move(path)) {}

Object::Object(Object&& o) noexcept
    : id_(std::exchange(o.id_, H5I_INVALID_HID)), close_(o.close_), file_(std::move(o.file_)),
      path_(std::move(o.path_)) {}

Object& Object::operator=(Object&& o) noexcept {
  if (this != &o) {
    if (id_ >= 0) close_(id_);
    id_ = std::exchange(o.id_, H5I_INVALID_HID);
    close_ = o.close_;
    file_ = std::move(o.file_);
    path_ = std::move(o.path_);
  }
  return *this;
}

Object::~Object() {
  if (id_ >= 0 && close_) close_(id_);
}

std::string Object::child(const std::string& name) const {
  if (name.empty()) return path_;
  if (!name.empty() && name[0] == '/') return name;
  return path_ == "/" ? "/" + name : path_ + "/" + name;
}

void Object::fail(const std::string& name, const std::string& what) const {
  h5::fail(file_, child(name), what);
}

bool Object::has_attr(const std::string& name) const {
  htri_t r = H5Aexists(id_, name.c_str());
  if (r < 0) fail("", "look for attribute '" + name + "' of");
  return r > 0;
}

void Object::set_attr_raw(const std::string& name, hid_t ftype, hid_t mtype, const void* data,
                          const hsize_t* n) {
  if (has_attr(name) && H5Adelete(id_, name.c_str()) < 0) fail("", "replace attribute '" + name + "' of");
  Space space = make_space(n, n ? 1 : 0);
  Attr a(H5Acreate2(id_, name.c_str(), ftype, space.get(), H5P_DEFAULT, H5P_DEFAULT));
  if (a.get() < 0) fail("", "create attribute '" + name + "' of");
  if ((!n || *n > 0) && H5Awrite(a.get(), mtype, data) < 0) fail("", "write attribute '" + name + "' of");
}

void Object::set_attr(const std::string& name, const std::string& value) {
  Type t = string_type(value.size());
  std::vector<char> buf(std::max<std::size_t>(value.size(), 1), '\0');
  std::copy(value.begin(), value.end(), buf.begin());
  set_attr_raw(name, t.get(), t.get(), buf.data(), nullptr);
}

void Object::set_attr(const std::string& name, const std::vector<std::string>& values) {
  std::size_t size = max_length(values);
  Type t = string_type(size);
  std::vector<char> buf(std::max<std::size_t>(size * values.size(), 1), '\0');
  for (std::size_t k = 0; k < values.size(); ++k) std::copy(values[k].begin(), values[k].end(), buf.begin() + k * size);
  hsize_t n = values.size();
  set_attr_raw(name, t.get(), t.get(), buf.data(), &n);
}

hsize_t Object::attr_size(const std::string& name) const {
  Attr a(H5Aopen(id_, name.c_str(), H5P_DEFAULT));
  if (a.get() < 0) fail("", "open attribute '" + name + "' of");
  Space s(H5Aget_space(a.get()));
  return element_count(s.get());
}

void Object::read_attr_raw(const std::string& name, hid_t mtype, void* out) const {
  Attr a(H5Aopen(id_, name.c_str(), H5P_DEFAULT));
  if (a.get() < 0) fail("", "open attribute '" + name + "' of");
  Space s(H5Aget_space(a.get()));
  if (element_count(s.get()) > 0 && H5Aread(a.get(), mtype, out) < 0) fail("", "read attribute '" + name + "' of");
}

std::vector<std::string> Object::attr_strings(const std::string& name) const {
  Attr a(H5Aopen(id_, name.c_str(), H5P_DEFAULT));
  if (a.get() < 0) fail("", "open attribute '" + name + "' of");
  Type ft(H5Aget_type(a.get()));
  Space s(H5Aget_space(a.get()));
  std::size_t n = element_count(s.get());
  if (H5Tget_class(ft.get()) != H5T_STRING) fail("", "read attribute '" + name + "' as a string of");
  auto read = [&](hid_t mt, void* buf) { return H5Aread(a.get(), mt, buf) >= 0; };
  std::vector<std::string> out = read_string_data(ft.get(), n, read, s.get());
  if (out.size() != n) fail("", "read string attribute '" + name + "' of");
  return out;
}

std::string Object::attr_string(const std::string& name) const {
  std::vector<std::string> v = attr_strings(name);
  if (v.size() != 1) fail("", "read one string from attribute '" + name + "' of");
  return v[0];
}

// ---- Dataset / Series ----------------------------------------------------------------------

Dataset::Dataset(hid_t id, std::string file, std::string path)
    : Object(id, H5Dclose, std::move(file), std::move(path)) {}

std::vector<hsize_t> Dataset::dims() const {
  Space s(H5Dget_space(id_));
  int rank = s.get() < 0 ? -1 : H5Sget_simple_extent_ndims(s.get());
  if (rank < 0) fail("", "get the shape of dataset");
  std::vector<hsize_t> d(static_cast<std::size_t>(rank));
  if (rank > 0) H5Sget_simple_extent_dims(s.get(), d.data(), nullptr);
  return d;
}

std::size_t Dataset::element_size() const {
  Type t(H5Dget_type(id_));
  if (t.get() < 0) fail("", "get the type of dataset");
  return H5Tget_size(t.get());
}

void Dataset::read_rows_raw(hsize_t first, hsize_t count, hid_t mtype, void* out) const {
  std::vector<hsize_t> d = dims();
  if (d.empty() || first + count > d[0])
    fail("", "read records [" + std::to_string(first) + ", " + std::to_string(first + count) + ") of dataset");
  if (count == 0) return;
  Space fs(H5Dget_space(id_));
  std::vector<hsize_t> start(d.size(), 0), cnt = d;
  start[0] = first;
  cnt[0] = count;
  Space ms = make_space(cnt.data(), static_cast<int>(cnt.size()));
  if (H5Sselect_hyperslab(fs.get(), H5S_SELECT_SET, start.data(), nullptr, cnt.data(), nullptr) < 0 ||
      H5Dread(id_, mtype, ms.get(), fs.get(), H5P_DEFAULT, out) < 0)
    fail("", "read records [" + std::to_string(first) + ", " + std::to_string(first + count) + ") of dataset");
}

Series::Series(hid_t id, std::string file, std::string path) : Dataset(id, std::move(file), std::move(path)) {
  std::vector<hsize_t> d = dims();
  if (d.empty()) fail("", "use as an extendable series the scalar dataset");
  rank_ = d.size();
  size_ = d[0];
  Plist dcpl(H5Dget_create_plist(id_));
  std::vector<hsize_t> chunk(rank_, 0);
  if (H5Pget_layout(dcpl.get()) != H5D_CHUNKED || H5Pget_chunk(dcpl.get(), static_cast<int>(rank_), chunk.data()) < 0)
    fail("", "use as an extendable series the non-chunked dataset");
  chunk_records_ = chunk[0];
  // Index insertions happen inside H5Dwrite (no chunk cache, see series_access) under this
  // transfer list: splitting the rightmost B-tree node keeps every existing entry but the last
  // in place (the default right ratio 0.9 moves the last 10%).
  dxpl_ = Plist(H5Pcreate(H5P_DATASET_XFER));
  if (dxpl_.get() < 0 || H5Pset_btree_ratios(dxpl_.get(), 0.1, 0.5, 1.0) < 0)
    fail("", "set up the transfer properties of dataset");
}

void Series::append_raw(const void* data, hsize_t count, hid_t mtype) {
  if (count == 0) return;
  std::vector<hsize_t> d = dims();
  std::vector<hsize_t> start(rank_, 0), cnt = d;
  start[0] = size_;
  cnt[0] = count;
  d[0] = size_ + count;
  if (H5Dset_extent(id_, d.data()) < 0) fail("", "extend dataset");
  hsize_t elements = 1;
  for (hsize_t c : cnt) elements *= c;
  if (elements == 0) {  // records of zero size (e.g. no bulk particles): nothing to write
    size_ += count;
    return;
  }
  Space fs(H5Dget_space(id_));
  Space ms = make_space(cnt.data(), static_cast<int>(rank_));
  if (fs.get() < 0 || H5Sselect_hyperslab(fs.get(), H5S_SELECT_SET, start.data(), nullptr, cnt.data(), nullptr) < 0 ||
      H5Dwrite(id_, mtype, ms.get(), fs.get(), dxpl_.get(), data) < 0)
    fail("", "append " + std::to_string(count) + " records to dataset");
  size_ += count;
}

void Series::append_from(const Series& src, hsize_t first, hsize_t count) {
  std::vector<hsize_t> d = src.dims();
  Type ft(H5Dget_type(src.id()));
  Type mt(H5Tget_native_type(ft.get(), H5T_DIR_ASCEND));
  if (mt.get() < 0) src.fail("", "get the element type of dataset");
  std::size_t record_bytes = H5Tget_size(mt.get());
  for (std::size_t k = 1; k < d.size(); ++k) record_bytes *= d[k];
  // Blocks of whole chunks of this series, so that a compressed one has each chunk written once.
  const hsize_t per_block = std::max<hsize_t>(1, (8u << 20) / std::max<std::size_t>(record_bytes, 1));
  const hsize_t block = std::max<hsize_t>(1, per_block / chunk_records_) * chunk_records_;
  std::vector<unsigned char> buf(std::min(block, std::max<hsize_t>(count, 1)) * record_bytes);
  for (hsize_t at = first; at < first + count; at += block) {
    const hsize_t n = std::min(block, first + count - at);
    src.read_rows_raw(at, n, mt.get(), buf.data());
    append_raw(buf.data(), n, mt.get());
  }
}

void Series::append_encoded_chunk(const std::vector<unsigned char>& encoded, hsize_t count) {
  if (count == 0) return;
  if (size_ % chunk_records_ != 0 || count > chunk_records_)
    fail("", "append an encoded chunk of " + std::to_string(count) + " records at record " + std::to_string(size_) +
             " (not a chunk boundary, or more than a chunk) to dataset");
  std::vector<hsize_t> d = dims(), offset(rank_, 0);
  offset[0] = size_;
  d[0] = size_ + count;
  if (H5Dset_extent(id_, d.data()) < 0) fail("", "extend dataset");
  if (H5Dwrite_chunk(id_, dxpl_.get(), 0, offset.data(), encoded.size(), encoded.data()) < 0)
    fail("", "write an encoded chunk at record " + std::to_string(size_) + " of dataset");
  size_ += count;
}

void Series::resize(hsize_t n) {
  std::vector<hsize_t> d = dims();
  d[0] = n;
  if (H5Dset_extent(id_, d.data()) < 0) fail("", "resize to " + std::to_string(n) + " records the dataset");
  size_ = n;
}

bool Series::stored(hsize_t first, hsize_t count) const {
  if (count == 0) return true;
  if (first + count > size_) return false;
  Space fs(H5Dget_space(id_));
  std::vector<hsize_t> offset(rank_, 0), one(rank_, 1);
  Space ms = make_space(one.data(), static_cast<int>(rank_));
  Type t(H5Dget_type(id_));
  std::vector<unsigned char> buf(H5Tget_size(t.get()));
  const hsize_t last = first + count - 1;
  for (hsize_t c = first / chunk_records_; c <= last / chunk_records_; ++c) {
    // The chunk lookup a read does (H5Dget_chunk_info_by_coord iterates instead, and can find an
    // entry that a lookup no longer reaches after a half-written node split).
    offset[0] = c * chunk_records_;
    hsize_t bytes = 0;
    bool ok = H5Dget_chunk_storage_size(id_, offset.data(), &bytes) >= 0 && bytes > 0;
    // One element of the chunk: fails if the chunk lies beyond the end recorded on disk.
    offset[0] = std::max(first, c * chunk_records_);
    ok = ok && H5Sselect_hyperslab(fs.get(), H5S_SELECT_SET, offset.data(), nullptr, one.data(), nullptr) >= 0 &&
         H5Dread(id_, t.get(), ms.get(), fs.get(), H5P_DEFAULT, buf.data()) >= 0;
    if (!ok) {
      H5Eclear2(H5E_DEFAULT);
      return false;
    }
  }
  return true;
}

// ---- Group ---------------------------------------------------------------------------------

Group::Group(hid_t id, std::string file, std::string path)
    : Object(id, H5Gclose, std::move(file), std::move(path)) {}

Group Group::create_group(const std::string& name) {
  Plist gcpl(H5Pcreate(H5P_GROUP_CREATE));
  H5Pset_obj_track_times(gcpl.get(), 0);
  hid_t g = H5Gcreate2(id_, name.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT);
  if (g < 0) fail(name, "create group");
  return Group(g, file_, child(name));
}

Group Group::group(const std::string& name) const {
  hid_t g = H5Gopen2(id_, name.c_str(), H5P_DEFAULT);
  if (g < 0) fail(name, "open group");
  return Group(g, file_, child(name));
}

bool Group::exists(const std::string& name) const {
  // H5Lexists fails (rather than answering false) when an intermediate link is missing.
  std::string prefix;
  std::size_t pos = 0;
  while (pos <= name.size()) {
    std::size_t next = name.find('/', pos);
    if (next == std::string::npos) next = name.size();
    prefix = name.substr(0, next);
    if (!prefix.empty() && prefix != "/") {
      htri_t r = H5Lexists(id_, prefix.c_str(), H5P_DEFAULT);
      if (r < 0) fail(prefix, "look for");
      if (r == 0) return false;
    }
    pos = next + 1;
  }
  return true;
}

void Group::write_raw(const std::string& name, hid_t ftype, hid_t mtype, const void* data,
                      const std::vector<hsize_t>& dims) {
  Space space = make_space(dims.data(), static_cast<int>(dims.size()));
  Plist dcpl(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_obj_track_times(dcpl.get(), 0);
  Dataset ds(H5Dcreate2(id_, name.c_str(), ftype, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), file_,
             child(name));
  if (ds.id() < 0) fail(name, "create dataset");
  if (element_count(space.get()) > 0 && H5Dwrite(ds.id(), mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    fail(name, "write dataset");
}

void Group::write(const std::string& name, const std::string& text) {
  Type t = string_type(text.size());
  std::vector<char> buf(std::max<std::size_t>(text.size(), 1), '\0');
  std::copy(text.begin(), text.end(), buf.begin());
  write_raw(name, t.get(), t.get(), buf.data(), {});
}

void Group::write(const std::string& name, const std::vector<std::string>& texts) {
  std::size_t size = max_length(texts);
  Type t = string_type(size);
  std::vector<char> buf(std::max<std::size_t>(size * texts.size(), 1), '\0');
  for (std::size_t k = 0; k < texts.size(); ++k) std::copy(texts[k].begin(), texts[k].end(), buf.begin() + k * size);
  write_raw(name, t.get(), t.get(), buf.data(), {texts.size()});
}

Dataset Group::dataset(const std::string& name) const {
  hid_t d = H5Dopen2(id_, name.c_str(), H5P_DEFAULT);
  if (d < 0) fail(name, "open dataset");
  return Dataset(d, file_, child(name));
}

void Group::copy_to(const std::string& name, Group& dst) const {
  if (H5Ocopy(id_, name.c_str(), dst.id(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT) < 0)
    fail(name, "copy to '" + dst.file_name() + "' the object");
}

std::vector<std::string> Group::read_strings(const std::string& name) const {
  Dataset ds = dataset(name);
  Type ft(H5Dget_type(ds.id()));
  Space s(H5Dget_space(ds.id()));
  std::size_t n = element_count(s.get());
  if (H5Tget_class(ft.get()) != H5T_STRING) fail(name, "read as strings the dataset");
  auto read = [&](hid_t mt, void* buf) { return H5Dread(ds.id(), mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf) >= 0; };
  std::vector<std::string> out = read_string_data(ft.get(), n, read, s.get());
  if (out.size() != n) fail(name, "read the string dataset");
  return out;
}

std::string Group::read_string(const std::string& name) const {
  std::vector<std::string> v = read_strings(name);
  if (v.size() != 1) fail(name, "read one string from dataset");
  return v[0];
}

namespace {
// Chunk cache for writing: none, so every chunk goes to the file (and into the chunk index)
// inside H5Dwrite, under the Series' transfer list, instead of at flush time under the default
// one; unfiltered chunks are written in place, only the bytes that change. (Reading uses the
// library's default cache.)
Plist write_through_access() {
  Plist dapl(H5Pcreate(H5P_DATASET_ACCESS));
  H5Pset_chunk_cache(dapl.get(), 0, 0, 1.0);
  return dapl;
}
}  // namespace

std::vector<std::string> Group::children() const {
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5L_info_t*, void* out) -> herr_t {
    static_cast<std::vector<std::string>*>(out)->push_back(name);
    return 0;
  };
  hsize_t at = 0;
  if (H5Literate(id_, H5_INDEX_NAME, H5_ITER_INC, &at, collect, &names) < 0) fail("", "list the members of group");
  return names;
}

Series Group::create_series(const std::string& name, const SeriesSpec& spec) {
  const int rank = 1 + static_cast<int>(spec.record.size());
  std::vector<hsize_t> dims{0}, maxdims{H5S_UNLIMITED}, chunk{std::max<hsize_t>(spec.chunk_records, 1)};
  for (hsize_t r : spec.record) {
    dims.push_back(r);
    maxdims.push_back(r == 0 ? H5S_UNLIMITED : r);  // chunk dims must not exceed fixed maxdims
    chunk.push_back(std::max<hsize_t>(r, 1));
  }
  Space space = make_space(dims.data(), rank, maxdims.data());
  Plist dcpl(H5Pcreate(H5P_DATASET_CREATE));
  // Fill time never: unfiltered chunks are then written directly, without first writing fill
  // values over the whole chunk (records past a series' size are never read).
  bool ok = H5Pset_obj_track_times(dcpl.get(), 0) >= 0 && H5Pset_chunk(dcpl.get(), rank, chunk.data()) >= 0 &&
            H5Pset_fill_time(dcpl.get(), H5D_FILL_TIME_NEVER) >= 0;
  using Filter = SeriesSpec::Filter;
  switch (spec.filter) {
    case Filter::None: break;
    case Filter::Deflate: ok = ok && H5Pset_shuffle(dcpl.get()) >= 0 && H5Pset_deflate(dcpl.get(), 1) >= 0; break;
    case Filter::ScaleOffsetInt:
      ok = ok && H5Pset_scaleoffset(dcpl.get(), H5Z_SO_INT, H5Z_SO_INT_MINBITS_DEFAULT) >= 0;
      break;
    case Filter::FixedDecimals: ok = ok && H5Pset_scaleoffset(dcpl.get(), H5Z_SO_FLOAT_DSCALE, spec.decimals) >= 0; break;
  }
  if (!ok) fail(name, "set up chunking and compression for dataset");
  Plist dapl = write_through_access();
  hid_t d = H5Dcreate2(id_, name.c_str(), spec.file_type, space.get(), H5P_DEFAULT, dcpl.get(), dapl.get());
  if (d < 0) fail(name, "create dataset");
  return Series(d, file_, child(name));
}

Series Group::series(const std::string& name, ChunkCache cache) const {
  hid_t d = H5Dopen2(id_, name.c_str(), H5P_DEFAULT);
  if (d < 0) fail(name, "open dataset");
  if (cache == ChunkCache::Read) return Series(d, file_, child(name));  // default cache (1 MiB)
  H5Dclose(d);  // (opened first to fail with a clear message if it is not there)
  Plist dapl = write_through_access();
  d = H5Dopen2(id_, name.c_str(), dapl.get());
  if (d < 0) fail(name, "open dataset");
  return Series(d, file_, child(name));
}

// ---- File ----------------------------------------------------------------------------------

namespace {
// File access: default (earliest) format bounds, so the superblock carries no "open for write"
// flag. For Access::Append the metadata cache never evicts, so metadata is written only by
// H5Fflush / H5Fclose, and allocations are page-aligned.
Plist file_access(Access access) {
  Plist fapl(H5Pcreate(H5P_FILE_ACCESS));
  // Readers take no file lock, so a trajectory can be read while its run still writes it (the
  // reader then sees the frames complete at its last flush).
  if (access == Access::Read && H5Pset_file_locking(fapl.get(), false, true) < 0)
    throw Error("HDF5: cannot turn off file locking: " + error_stack_text());
  if (access == Access::Append) {
    // Every object at the start of a 4096-byte page: one no bigger than a page is then written by
    // a write a kill cannot tear (the kernel checks for it between pages).
    if (H5Pset_alignment(fapl.get(), 1, 4096) < 0)
      throw Error("HDF5: cannot set the allocation alignment: " + error_stack_text());
    H5AC_cache_config_t c;
    c.version = H5AC__CURR_CACHE_CONFIG_VERSION;
    H5Pget_mdc_config(fapl.get(), &c);
    c.evictions_enabled = 0;
    c.incr_mode = H5C_incr__off;
    c.flash_incr_mode = H5C_flash_incr__off;
    c.decr_mode = H5C_decr__off;
    c.set_initial_size = 1;
    c.initial_size = 16u << 20;
    c.max_size = std::max<std::size_t>(c.max_size, c.initial_size);
    if (H5Pset_mdc_config(fapl.get(), &c) < 0)
      throw Error("HDF5: cannot configure the metadata cache: " + error_stack_text());
  }
  return fapl;
}
}  // namespace

File::File(hid_t id, std::string path) : Object(id, H5Fclose, std::move(path), "/") {}

File File::create(const std::string& path, Access access, unsigned istore_k) {
  silence_errors();
  Plist fapl = file_access(access);
  Plist fcpl(H5Pcreate(H5P_FILE_CREATE));
  if (istore_k > 0 && H5Pset_istore_k(fcpl.get(), istore_k) < 0) h5::fail(path, "", "set istore_k for file");
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get());
  if (f < 0) h5::fail(path, "", "create file");
  return File(f, path);
}

File File::open(const std::string& path, Access access) {
  silence_errors();
  Plist fapl = file_access(access);
  hid_t f = H5Fopen(path.c_str(), access == Access::Read ? H5F_ACC_RDONLY : H5F_ACC_RDWR, fapl.get());
  if (f < 0) h5::fail(path, "", "open file");
  return File(f, path);
}

Group File::root() const {
  hid_t g = H5Gopen2(id_, "/", H5P_DEFAULT);
  if (g < 0) fail("", "open root group");
  return Group(g, file_, "/");
}

void File::flush() {
  if (H5Fflush(id_, H5F_SCOPE_GLOBAL) < 0) fail("", "flush");
}

void File::close() {
  hid_t id = std::exchange(id_, H5I_INVALID_HID);
  if (id >= 0 && H5Fclose(id) < 0) h5::fail(file_, "", "close file");
}

}  // namespace tumbler::h5
