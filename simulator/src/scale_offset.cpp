// HDF5 scale-offset chunks, D-scale for float64 (scale_offset.hpp).
#include "scale_offset.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace tumbler::h5 {

namespace {

constexpr std::size_t kHeader = 21;

void write_header(std::vector<unsigned char>& out, std::uint32_t minbits, double min) {
  std::fill(out.begin(), out.begin() + kHeader, static_cast<unsigned char>(0));
  for (int k = 0; k < 4; ++k) out[static_cast<std::size_t>(k)] = static_cast<unsigned char>(minbits >> (8 * k));
  out[4] = 8;  // bytes of the minimum that follow
  std::uint64_t bits = 0;
  std::memcpy(&bits, &min, sizeof bits);
  for (int k = 0; k < 8; ++k) out[5 + static_cast<std::size_t>(k)] = static_cast<unsigned char>(bits >> (8 * k));
}

}  // namespace

void encode_scale_offset(const double* v, std::size_t n, int decimals, std::vector<unsigned char>& out) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  bool finite = true;
  for (std::size_t i = 0; i < n; ++i) {
    lo = std::min(lo, v[i]);
    hi = std::max(hi, v[i]);
    finite = finite && v[i] - v[i] == 0.0;  // false for NaN and infinities
  }
  const double scale = std::pow(10.0, decimals);
  // The minimum on the 10^-decimals grid, so that a value is stored as the nearest multiple of
  // 10^-decimals whatever chunk holds it (up to the decoder's float64 rounding).
  double origin = std::floor(lo * scale) / scale;
  if (origin > lo) origin -= 1.0 / scale;
  lo = origin;
  const double span = (hi - lo) * scale;
  if (n == 0 || !finite || !(span < 0x1p53)) {  // stored whole: the decoder copies it back
    out.resize(kHeader + 8 * n);
    write_header(out, 64, 0.0);
    if (n > 0) std::memcpy(out.data() + kHeader, v, 8 * n);
    return;
  }
  // q in [0, q_max]; minbits leaves the all-ones code (a fill value to the decoder) unused.
  const auto q_max = static_cast<std::uint64_t>(span + 0.5);
  const auto minbits = static_cast<std::uint32_t>(std::bit_width(q_max + 1));
  out.assign(kHeader + n * minbits / 8 + 1, 0);  // the library's size for this chunk
  write_header(out, minbits, lo);
  unsigned char* p = out.data() + kHeader;
  std::uint64_t acc = 0;  // bits not yet stored are its lowest `bits`
  std::uint32_t bits = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto q = static_cast<std::uint64_t>((v[i] - lo) * scale + 0.5);  // >= 0: round half up
    acc = (acc << minbits) | q;
    bits += minbits;
    while (bits >= 8) {
      bits -= 8;
      *p++ = static_cast<unsigned char>(acc >> bits);
    }
  }
  if (bits > 0) *p = static_cast<unsigned char>(acc << (8 - bits));
}

}  // namespace tumbler::h5
