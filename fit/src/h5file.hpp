// A small RAII layer over the HDF5 C API for the fit: reading whole datasets and attributes of a
// fields file, writing the residual map.
//
// Design:
// - The fit reads a few dozen fixed-size datasets whole, so there is no partial I/O, no extendable
//   datasets and no caching policy here (compare simulator/src/h5.hpp, which serves the
//   crash-safe trajectory writer and is not shared across modules on purpose).
// - Every failure is an h5file::Error whose message names the file and the object
//   ("fields.h5: missing dataset '/fields/spheres/Phi_k'"), so the CLI can print it as is.
//   HDF5's automatic error printing is switched off; existence is checked link by link with
//   H5Lexists before anything is opened, so a missing item never reaches the HDF5 error stack.
// - Values are read in the native type of the request (f64 or i32); HDF5 converts from the file's
//   type, so a file written as f32 still reads.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace tumbler::fit::h5file {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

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
  bool valid() const { return id_ >= 0; }
  void reset() {
    if (id_ >= 0) Close(id_);
    id_ = H5I_INVALID_HID;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
};

// A whole dataset read into memory: values (row-major) and its shape.
template <class T>
struct Array {
  std::vector<T> values;
  std::vector<hsize_t> dims;
};

// A file opened for reading or created for writing. Paths are absolute within the file ("/a/b").
class File {
 public:
  static File open_read(const std::string& path);
  static File create(const std::string& path);  // truncates
  const std::string& name() const { return name_; }

  // Whether the object (group or dataset) at `path` exists; every parent is checked first.
  bool exists(const std::string& path) const;
  bool has_attr(const std::string& object, const std::string& attr) const;
  // Names of the links directly below a group, in name order.
  std::vector<std::string> children(const std::string& group) const;

  // Throw Error "<file>: missing dataset '<path>'" when absent.
  Array<double> read_f64(const std::string& path) const;
  Array<std::int32_t> read_i32(const std::string& path) const;
  std::vector<double> attr_f64(const std::string& object, const std::string& attr) const;
  std::vector<std::int32_t> attr_i32(const std::string& object, const std::string& attr) const;
  std::string attr_string(const std::string& object, const std::string& attr) const;

  // Writing: parent groups are created as needed.
  void write(const std::string& path, const std::vector<double>& values, const std::vector<hsize_t>& dims);
  void write(const std::string& path, const std::vector<std::int32_t>& values, const std::vector<hsize_t>& dims);
  void write_string(const std::string& path, const std::string& text);
  void set_attr(const std::string& object, const std::string& attr, const std::vector<double>& values);
  void set_attr(const std::string& object, const std::string& attr, const std::vector<std::int32_t>& values);
  void set_attr(const std::string& object, const std::string& attr, const std::string& text);
  void ensure_group(const std::string& path);
  void close();

  [[noreturn]] void fail(const std::string& what) const;

 private:
  File(hid_t id, std::string name) : id_(id), name_(std::move(name)) {}
  void read_raw(const std::string& path, hid_t mem_type, void* out, std::size_t n) const;
  std::vector<hsize_t> dataset_dims(const std::string& path) const;
  void write_raw(const std::string& path, hid_t file_type, hid_t mem_type, const void* data,
                 const std::vector<hsize_t>& dims);
  std::size_t attr_size(const std::string& object, const std::string& attr) const;
  void read_attr_raw(const std::string& object, const std::string& attr, hid_t mem_type, void* out) const;
  void set_attr_raw(const std::string& object, const std::string& attr, hid_t file_type, hid_t mem_type,
                    const void* data, hsize_t n);

  Handle<H5Fclose> id_;
  std::string name_;
};

}  // namespace tumbler::fit::h5file
