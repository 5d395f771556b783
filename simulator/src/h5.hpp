// Small RAII layer over the HDF5 C API, used by the trajectory and checkpoint files.
//
// Design:
// - Every open HDF5 object (file, group, dataset) is an `Object` that owns its hid_t and knows the
//   file name and its path in the file, so every failure becomes an h5::Error whose message names
//   both ("HDF5: cannot open dataset '/a/b' in 'run.h5': <innermost HDF5 message>"). HDF5's own
//   automatic error printing is switched off (per thread: the Debian library is thread-safe, which
//   makes that setting thread-local) and the message is built from the error stack instead.
// - Elements are typed through TypeOf<T>: the memory type is the native one, the file type is the
//   explicit little-endian IEEE/two's-complement one, so files are the same on every machine and
//   doubles round-trip bit for bit.
// - `Series` is a dataset extendable along its first dimension that knows how many records it
//   holds ("a dataset type that knows its frames", as GROMACS fileio/h5md). Records are frames for
//   per-frame data and rows for the flat contact arrays.
// - Crash safety (see trajectory.cpp for the whole argument): a file opened with Access::Append
//   keeps all metadata in memory until flush() (metadata-cache evictions off), and a Series
//   opened for writing has no chunk cache, so its chunks reach the file, and the chunk index,
//   inside append(). Between two flushes the file on disk then only changes by raw data written
//   to space it does not yet reference, or by unfiltered chunks updated in place. Its allocations
//   are aligned to 4096-byte pages, so an object no bigger than a page is written within one
//   page, which a kill cannot tear. A compressed
//   Series must only ever have whole chunks written once (HDF5 frees and reallocates a rewritten
//   compressed chunk, possibly over data the on-disk index still points to); the caller chooses
//   compression accordingly. `Series::stored()` lets a reader check that the chunks holding some
//   records are found by a chunk lookup and can be read.
#pragma once

#include <hdf5.h>

#include <concepts>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace tumbler::h5 {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Switches off HDF5's automatic error-stack printing for the calling thread.
void silence_errors();

// Throws Error "HDF5: cannot <what> '<object>' in '<file>': <messages from the HDF5 error
// stack>" (without the object part when `object` is empty), clearing the stack.
[[noreturn]] void fail(const std::string& file, const std::string& object, const std::string& what);

// Owns one hid_t and closes it with the matching H5?close.
template <herr_t (*Close)(hid_t)>
class Handle {
 public:
  Handle() = default;
  explicit Handle(hid_t id) : id_(id) {}
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }
  hid_t get() const { return id_; }
  void reset() {
    if (id_ >= 0) Close(id_);
    id_ = H5I_INVALID_HID;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
};
using Space = Handle<H5Sclose>;
using Type = Handle<H5Tclose>;
using Plist = Handle<H5Pclose>;
using Attr = Handle<H5Aclose>;

template <class T>
struct TypeOf;
template <>
struct TypeOf<double> {
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
  static hid_t file() { return H5T_IEEE_F64LE; }
};
template <>
struct TypeOf<float> {
  static hid_t mem() { return H5T_NATIVE_FLOAT; }
  static hid_t file() { return H5T_IEEE_F32LE; }
};
template <>
struct TypeOf<std::int32_t> {
  static hid_t mem() { return H5T_NATIVE_INT32; }
  static hid_t file() { return H5T_STD_I32LE; }
};
template <>
struct TypeOf<std::int64_t> {
  static hid_t mem() { return H5T_NATIVE_INT64; }
  static hid_t file() { return H5T_STD_I64LE; }
};
template <>
struct TypeOf<std::uint64_t> {
  static hid_t mem() { return H5T_NATIVE_UINT64; }
  static hid_t file() { return H5T_STD_U64LE; }
};
template <>
struct TypeOf<std::uint8_t> {
  static hid_t mem() { return H5T_NATIVE_UINT8; }
  static hid_t file() { return H5T_STD_U8LE; }
};
template <class T>
concept Element = requires { TypeOf<T>::mem(); };

// An open file, group or dataset: owns its id, knows its file name and path; carries attributes.
class Object {
 public:
  Object(Object&& o) noexcept;
  Object& operator=(Object&& o) noexcept;
  Object(const Object&) = delete;
  Object& operator=(const Object&) = delete;
  ~Object();

  hid_t id() const { return id_; }
  const std::string& file_name() const { return file_; }
  const std::string& path() const { return path_; }
  // Path of a child `name` of this object, for messages and opening.
  std::string child(const std::string& name) const;
  [[noreturn]] void fail(const std::string& name, const std::string& what) const;

  bool has_attr(const std::string& name) const;
  // Attributes are replaced if they exist. Scalars, 1-D vectors and (arrays of) strings.
  void set_attr(const std::string& name, const std::string& value);
  void set_attr(const std::string& name, const char* value) { set_attr(name, std::string(value)); }
  void set_attr(const std::string& name, const std::vector<std::string>& values);
  template <Element T>
  void set_attr(const std::string& name, T value) {
    set_attr_raw(name, TypeOf<T>::file(), TypeOf<T>::mem(), &value, nullptr);
  }
  template <Element T>
  void set_attr(const std::string& name, const std::vector<T>& values) {
    hsize_t n = values.size();
    set_attr_raw(name, TypeOf<T>::file(), TypeOf<T>::mem(), values.data(), &n);
  }
  std::string attr_string(const std::string& name) const;
  std::vector<std::string> attr_strings(const std::string& name) const;
  template <Element T>
  T attr(const std::string& name) const {
    std::vector<T> v = attr_vector<T>(name);
    if (v.size() != 1) fail(name, "read a scalar from attribute of " + std::to_string(v.size()) + " elements");
    return v[0];
  }
  template <Element T>
  std::vector<T> attr_vector(const std::string& name) const {
    std::vector<T> out(attr_size(name));
    read_attr_raw(name, TypeOf<T>::mem(), out.data());
    return out;
  }

 protected:
  Object(hid_t id, herr_t (*close)(hid_t), std::string file, std::string path);
  void set_attr_raw(const std::string& name, hid_t ftype, hid_t mtype, const void* data,
                    const hsize_t* n /* nullptr: scalar */);
  hsize_t attr_size(const std::string& name) const;
  void read_attr_raw(const std::string& name, hid_t mtype, void* out) const;

  hid_t id_ = H5I_INVALID_HID;
  herr_t (*close_)(hid_t) = nullptr;
  std::string file_, path_;
};

class Dataset : public Object {
 public:
  std::vector<hsize_t> dims() const;
  // Records [first, first + count) along the first dimension, all of every other dimension.
  template <Element T>
  void read_rows(hsize_t first, hsize_t count, T* out) const {
    read_rows_raw(first, count, TypeOf<T>::mem(), out);
  }
  template <Element T>
  std::vector<T> read_all(std::vector<hsize_t>* dims_out = nullptr) const;
  // The file datatype's size in bytes (4 for float32 ...).
  std::size_t element_size() const;

 protected:
  friend class Group;
  Dataset(hid_t id, std::string file, std::string path);
  void read_rows_raw(hsize_t first, hsize_t count, hid_t mtype, void* out) const;
};

// Shape and storage of a Series.
struct SeriesSpec {
  hid_t file_type = H5I_INVALID_HID;  // e.g. TypeOf<double>::file()
  std::vector<hsize_t> record;        // shape of one record; empty: scalar records
  hsize_t chunk_records = 1;          // records per chunk
  // A filter other than None compresses chunks: only for series whose chunks are each written
  // once, whole (see the top of this file).
  enum class Filter {
    None,
    Deflate,         // shuffle + deflate(1), lossless
    ScaleOffsetInt,  // HDF5's scale-offset for integers, the fewest bits per chunk: lossless
    FixedDecimals,   // HDF5's scale-offset for floats (D-scale): values rounded to `decimals` places
  } filter = Filter::None;
  int decimals = 0;  // for FixedDecimals
};

// A dataset extendable along its first dimension that knows how many records it holds.
class Series : public Dataset {
 public:
  hsize_t size() const { return size_; }
  hsize_t chunk_records() const { return chunk_records_; }
  // Extend by `count` records and write them (record-major, `count * record elements` values).
  template <Element T>
  void append(const T* data, hsize_t count) {
    append_raw(data, count, TypeOf<T>::mem());
  }
  template <Element T>
  void append(T value) {
    append_raw(&value, 1, TypeOf<T>::mem());
  }
  // Append records [first, first + count) of `src` (same record shape), in blocks of whole
  // chunks of this series (each chunk written once when this series' size is a multiple of its
  // chunk), in the file's own element type (no conversion).
  void append_from(const Series& src, hsize_t first, hsize_t count);
  // Extend by `count` records (at most a chunk, from a chunk boundary) and store `encoded` as
  // their chunk, already in the encoding of the dataset's filters (H5Dwrite_chunk): the chunk is
  // written once, whole, like any chunk of a compressed Series.
  void append_encoded_chunk(const std::vector<unsigned char>& encoded, hsize_t count);
  // Grow (new records are undefined until written) or shrink (records beyond n are discarded).
  void resize(hsize_t n);
  // Whether every chunk holding records [first, first + count) is found by the chunk lookup a
  // read uses and can be read (it lies below the end of the file recorded on disk).
  bool stored(hsize_t first, hsize_t count) const;

 private:
  friend class Group;
  Series(hid_t id, std::string file, std::string path);
  void append_raw(const void* data, hsize_t count, hid_t mtype);
  hsize_t size_ = 0;
  hsize_t chunk_records_ = 1;
  std::size_t rank_ = 1;
  Plist dxpl_;
};

// Chunk cache of an opened Series: WriteThrough for appending (see h5.cpp), Read for reading.
enum class ChunkCache { Read, WriteThrough };

class Group : public Object {
 public:
  Group create_group(const std::string& name);
  Group group(const std::string& name) const;
  // Whether a link `name` (a child, or a relative path whose parents exist) exists.
  bool exists(const std::string& name) const;
  // The names of the group's members, in name order.
  std::vector<std::string> children() const;

  // Fixed-size datasets, written whole. Empty dims: a scalar. Zero-sized dims are fine.
  template <Element T>
  void write(const std::string& name, const T* data, const std::vector<hsize_t>& dims) {
    write_raw(name, TypeOf<T>::file(), TypeOf<T>::mem(), data, dims);
  }
  template <Element T>
  void write(const std::string& name, const std::vector<T>& values) {
    write(name, values.data(), {values.size()});
  }
  template <Element T>
  void write_scalar(const std::string& name, T value) {
    write(name, &value, {});
  }
  // Strings: a scalar dataset / a 1-D dataset of fixed-length, null-padded UTF-8 strings.
  void write(const std::string& name, const std::string& text);
  void write(const std::string& name, const std::vector<std::string>& texts);

  Dataset dataset(const std::string& name) const;
  // Copy the object `name` (with attributes and, for a group, everything below it) into `dst`.
  void copy_to(const std::string& name, Group& dst) const;
  template <Element T>
  std::vector<T> read(const std::string& name, std::vector<hsize_t>* dims = nullptr) const {
    return dataset(name).read_all<T>(dims);
  }
  template <Element T>
  T read_scalar(const std::string& name) const;
  std::string read_string(const std::string& name) const;
  std::vector<std::string> read_strings(const std::string& name) const;

  // Created series are opened WriteThrough.
  Series create_series(const std::string& name, const SeriesSpec& spec);
  Series series(const std::string& name, ChunkCache cache = ChunkCache::Read) const;

 private:
  friend class File;
  Group(hid_t id, std::string file, std::string path);
  void write_raw(const std::string& name, hid_t ftype, hid_t mtype, const void* data,
                 const std::vector<hsize_t>& dims);
};

enum class Access {
  Read,       // read only
  ReadWrite,  // read-write, default caching
  Append,     // read-write, metadata reaches the disk only in flush(), allocations page-aligned (see top of file)
};

class File : public Object {
 public:
  // Create (truncating any file there). Access::Append or Access::ReadWrite. `istore_k`: half the
  // entries of a chunk-index B-tree node (H5Pset_istore_k; 0: the library's default, 32).
  static File create(const std::string& path, Access access = Access::ReadWrite, unsigned istore_k = 0);
  static File open(const std::string& path, Access access);
  Group root() const;
  void flush();  // H5Fflush(H5F_SCOPE_GLOBAL)
  void close();  // checked close; the destructor closes unchecked

 private:
  File(hid_t id, std::string path);
};

// Implementation of the templates.
template <Element T>
std::vector<T> Dataset::read_all(std::vector<hsize_t>* dims_out) const {
  std::vector<hsize_t> d = dims();
  hsize_t n = 1;
  for (hsize_t x : d) n *= x;
  std::vector<T> out(n);
  if (n > 0) {
    if (d.empty()) {
      if (H5Dread(id_, TypeOf<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) fail("", "read");
    } else {
      read_rows_raw(0, d[0], TypeOf<T>::mem(), out.data());
    }
  }
  if (dims_out) *dims_out = d;
  return out;
}

template <Element T>
T Group::read_scalar(const std::string& name) const {
  std::vector<hsize_t> d;
  std::vector<T> v = read<T>(name, &d);
  if (!d.empty() || v.size() != 1) fail(name, "read as a scalar");
  return v[0];
}

}  // namespace tumbler::h5
