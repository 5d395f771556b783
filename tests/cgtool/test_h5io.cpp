// cgtool's reader decodes the chunks of scale-offset (D-scale) float64 datasets itself
// (h5io.hpp): every value must be the one HDF5's own decoder gives, bit for bit, whatever the
// read's stride and range. The datasets are written by HDF5's own encoder: random values, a
// constant chunk (minbits 0), a partly filled last chunk, values at the fill value, and a
// dataset with a user-defined fill value (whose all-ones code the decoder maps to it).
#include "h5io.hpp"
#include "synthetic.hpp"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstring>
#include <random>
#include <tuple>
#include <cmath>
#include <algorithm>
#include <string>
#include <vector>

namespace {

constexpr hsize_t kChunk = 7, kRecord = 3, kRecords = 40;  // 5 whole chunks and 5 records of a sixth

std::vector<double> values(int kind) {
  std::mt19937_64 rng(11 + kind);
  std::uniform_real_distribution<double> u(-15.0, 15.0);
  std::vector<double> v(kRecords * kRecord);
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = u(rng);
  for (std::size_t k = kChunk * kRecord; k < 2 * kChunk * kRecord; ++k) v[k] = 2.25;  // a constant chunk
  for (std::size_t k = 3 * kChunk * kRecord; k < 3 * kChunk * kRecord + 5; ++k) v[k] = -1.0;  // the fill value below
  return v;
}

// Writes `v` as [kRecords, kRecord] float64 with HDF5's scale-offset filter, 2 decimals.
void write(const std::string& path, const std::vector<double>& v, bool user_fill) {
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hsize_t dims[2] = {kRecords, kRecord}, chunk[2] = {kChunk, kRecord};
  const hid_t space = H5Screate_simple(2, dims, nullptr), dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(dcpl, 2, chunk);
  if (user_fill) {
    const double fill = -1.0;
    H5Pset_fill_value(dcpl, H5T_NATIVE_DOUBLE, &fill);
  }
  H5Pset_scaleoffset(dcpl, H5Z_SO_FLOAT_DSCALE, 2);
  const hid_t d = H5Dcreate2(f, "x", H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  ASSERT_GE(d, 0);
  ASSERT_GE(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
  H5Dclose(d), H5Pclose(dcpl), H5Sclose(space), H5Fclose(f);
}

std::vector<double> library_read(const std::string& path) {
  std::vector<double> out(kRecords * kRecord);
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), d = H5Dopen2(f, "x", H5P_DEFAULT);
  H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data());
  H5Dclose(d), H5Fclose(f);
  return out;
}

TEST(H5io, ScaleOffsetChunksDecodeAsTheLibrarysDecoder) {
  const std::string dir = cgtest::temp_dir("h5io_scaleoffset");
  for (const bool user_fill : {false, true}) {
    SCOPED_TRACE(user_fill ? "user-defined fill value" : "default fill value");
    const std::string path = dir + "/x.h5";
    const std::vector<double> v = values(user_fill ? 1 : 0);
    write(path, v, user_fill);
    const std::vector<double> want = library_read(path);
    double worst = 0;
    for (std::size_t k = 0; k < v.size(); ++k) worst = std::max(worst, std::abs(want[k] - v[k]));
    EXPECT_LT(worst, 0.011);  // sanity: the library's encoding keeps 2 decimals (it rounds twice)
    tumbler::cg::h5io::Reader r(path);
    const auto s = r.series("/x");
    for (const auto& [first, count, stride] : {std::tuple<hsize_t, hsize_t, hsize_t>{0, kRecords, 1}, {3, 12, 3},
                                              {39, 1, 1}, {5, 5, 7}, {20, 1, 1}}) {
      std::vector<double> got(count * kRecord);
      s.read(first, count, stride, got.data());
      for (hsize_t k = 0; k < count; ++k)
        for (hsize_t c = 0; c < kRecord; ++c) {
          const double a = got[k * kRecord + c], b = want[(first + k * stride) * kRecord + c];
          EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0) << "record " << first + k * stride << "." << c << ": " << a << " vs " << b;
        }
    }
  }
}

}  // namespace
