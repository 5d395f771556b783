// Chunks in the encoding of HDF5's scale-offset filter (H5Z_FILTER_SCALEOFFSET, D-scale for
// float64), made here instead of by the library, whose filter costs about 40 ns a value (measured
// on this project's machines: 10 ms for a chunk of 256 000 values) against about 2 ns here. The
// chunks are written with H5Dwrite_chunk into a dataset created with that filter, so every HDF5
// reader decodes them as the library's own (docs/trajectory-format.md, "Precision").
//
// The encoding (the HDF Group's format, read from its documentation and decoder): a 21-byte
// header (minbits as 4 bytes little endian; the byte 8; the chunk's minimum as the 8 bytes of a
// little-endian float64, here the chunk's smallest value rounded down to a multiple of 10^-D, so
// that every value is stored as its nearest multiple of 10^-D, whatever chunk holds it; 8 zero
// bytes), then each value's q = round((x - min) 10^D) in its low
// `minbits` bits, as one bit stream, most significant bit first, zero padded. The decoder gives
// q / 10^D + min, or, where q has all minbits bits set, the dataset's fill value when one is
// defined, so q never takes that value here. A chunk with a value that is not finite, or whose
// range needs more than 53 bits, is stored whole (minbits = 64: the decoder copies it back bit
// for bit).
#pragma once

#include <cstddef>
#include <vector>

namespace tumbler::h5 {

// Encodes the `n` float64 values of one whole chunk, keeping `decimals` decimal places: each
// value becomes its nearest multiple of 10^-decimals (an absolute error of at most
// 0.5 10^-decimals), up to the rounding of the decoder's float64 arithmetic.
// `out` is resized to the encoded size.
void encode_scale_offset(const double* values, std::size_t n, int decimals, std::vector<unsigned char>& out);

}  // namespace tumbler::h5
