// cgtool's own small RAII layer over the HDF5 C API: reading trajectory files and writing the
// fields file. (The simulator has its own; cgtool depends on the documented file only.)
//
// Design:
// - `Handle` owns one hid_t and closes it with the matching H5?close; every failure becomes a
//   cg::InputError (bad or unreadable input) or h5io::Error (output) whose message names the file
//   and the object ("'/contacts/offset' in 'run.h5': ...").
// - Reads convert to the native type asked for (a single-precision trajectory reads into
//   doubles), so callers always get f64 / i32 / i64.
// - `chunk_readable` is rule 2 of docs/trajectory-format.md "Complete frames": the chunk holding
//   a record is found by a chunk lookup (H5Dget_chunk_storage_size > 0) and one element of it
//   can be read.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace tumbler::cg::h5io {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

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
  bool valid() const { return id_ >= 0; }
  hid_t release() { return std::exchange(id_, H5I_INVALID_HID); }
  void reset() {
    if (id_ >= 0) Close(id_);
    id_ = H5I_INVALID_HID;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
};
using FileH = Handle<H5Fclose>;
using GroupH = Handle<H5Gclose>;
using DsetH = Handle<H5Dclose>;
using SpaceH = Handle<H5Sclose>;
using TypeH = Handle<H5Tclose>;
using PlistH = Handle<H5Pclose>;
using AttrH = Handle<H5Aclose>;

// Switch off HDF5's automatic error printing (this thread).
void silence_errors();
// The innermost message of the HDF5 error stack, and clear it.
std::string stack_message();

// ---- reading -------------------------------------------------------------------------------

// A trajectory opened read only. Every error names `path` and the object.
class Reader {
 public:
  explicit Reader(const std::string& path);  // throws InputError
  const std::string& path() const { return path_; }
  bool exists(const std::string& object) const;  // every component of an absolute path
  bool has_attr(const std::string& object, const std::string& name) const;
  std::vector<double> attr_f64(const std::string& object, const std::string& name) const;
  std::vector<std::int64_t> attr_i64(const std::string& object, const std::string& name) const;
  std::string attr_string(const std::string& object, const std::string& name) const;
  std::vector<std::string> attr_strings(const std::string& object, const std::string& name) const;

  std::vector<hsize_t> dims(const std::string& dataset) const;
  std::size_t element_size(const std::string& dataset) const;  // bytes of the stored type
  std::vector<double> read_f64(const std::string& dataset) const;
  std::vector<std::int64_t> read_i64(const std::string& dataset) const;
  std::vector<std::string> read_strings(const std::string& dataset) const;

  // An open dataset for repeated hyperslab reads along the first axis.
  class Series {
   public:
    Series() = default;
    // Records first, first + stride, ..., (count of them), all of the other axes.
    void read(hsize_t first, hsize_t count, hsize_t stride, double* out) const;
    void read(hsize_t first, hsize_t count, hsize_t stride, std::int64_t* out) const;
    void read(hsize_t first, hsize_t count, hsize_t stride, std::int32_t* out) const;
    hsize_t size() const { return dims_.empty() ? 0 : dims_[0]; }
    hsize_t record_elements() const;
    // Rule 2: every chunk holding records [first, first + count) is found and readable.
    bool chunks_readable(hsize_t first, hsize_t count) const;
    const std::string& name() const { return name_; }

   private:
    friend class Reader;
    void read_raw(hsize_t first, hsize_t count, hsize_t stride, hid_t mtype, void* out) const;
    // Float64 data in the encoding of HDF5's scale-offset filter (D-scale; tumbler-sim's "fixed"
    // precision) is decoded here a chunk at a time, with the library's arithmetic (the same
    // values), since the library's decoder costs about 8 ns a value.
    void read_decoded(hsize_t first, hsize_t count, hsize_t stride, double* out) const;
    const double* decoded_chunk(hsize_t c) const;  // the values of chunk c (the last one kept)
    std::string file_, name_;
    DsetH d_;
    std::vector<hsize_t> dims_;
    hsize_t chunk0_ = 0;  // records per chunk along the first axis (0: contiguous)
    struct ScaleOffset {
      int decimals = -1;  // >= 0: the dataset is encoded so
      hsize_t elements = 0;  // values per chunk
      bool fill_defined = false;
      double fill = 0.0;
    } so_;
    mutable std::vector<unsigned char> raw_;
    mutable std::vector<double> decoded_;
    mutable hsize_t decoded_index_ = ~hsize_t{0};
  };
  Series series(const std::string& dataset) const;

 private:
  [[noreturn]] void fail(const std::string& object, const std::string& what) const;
  std::string path_;
  FileH f_;
};

// ---- writing -------------------------------------------------------------------------------

class Writer {
 public:
  explicit Writer(const std::string& path);  // creates / truncates; throws Error
  void close();
  // Groups along the path are created as needed.
  void write(const std::string& dataset, const double* data, const std::vector<hsize_t>& dims);
  void write(const std::string& dataset, const std::int32_t* data, const std::vector<hsize_t>& dims);
  void write(const std::string& dataset, const std::int64_t* data, const std::vector<hsize_t>& dims);
  void write(const std::string& dataset, const std::string& text);
  void write(const std::string& dataset, const std::vector<std::string>& texts);  // 1-D, fixed length
  void attr(const std::string& object, const std::string& name, const std::vector<double>& v);
  void attr(const std::string& object, const std::string& name, const std::vector<std::int32_t>& v);
  void attr(const std::string& object, const std::string& name, double v) { attr(object, name, std::vector<double>{v}); }
  void attr(const std::string& object, const std::string& name, std::int32_t v) {
    attr(object, name, std::vector<std::int32_t>{v});
  }
  void attr(const std::string& object, const std::string& name, const std::string& v);
  void attr(const std::string& object, const std::string& name, const std::vector<std::string>& v);
  void group(const std::string& path);

 private:
  void write_raw(const std::string& dataset, hid_t ftype, hid_t mtype, const void* data,
                 const std::vector<hsize_t>& dims);
  void attr_raw(const std::string& object, const std::string& name, hid_t ftype, hid_t mtype,
                const void* data, hsize_t n, bool scalar);
  [[noreturn]] void fail(const std::string& object, const std::string& what) const;
  std::string path_;
  FileH f_;
};

}  // namespace tumbler::cg::h5io
