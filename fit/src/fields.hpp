// The part of a fields file (docs/fields-format.md) the drag fit needs, loaded and validated.
//
// What is read, per constituent ν (every group under /fields except `bulk`; the project's files
// have `spheres` and `spheroids`): volume_fraction φ^ν, percolation_velocity u_n^ν − u_n, Phi_k,
// Phi_g, density ρ^ν and velocity u^ν; and bulk/flowing, bulk/density ρ, bulk/velocity u. The same
// per-constituent fields of every time block, /blocks/<b>/fields/<ν>/..., b = 0 .. blocks@count−1,
// for the bootstrap.
//
// Validation (every failure is a FieldsError naming the file and the dataset; the CLI exits 2):
// - /@format_version must exist and have major version 1 (any minor version is accepted: minor
//   versions only add items);
// - every dataset above must exist with the grid's shape S (vectors S×3);
// - the flowing layer (bulk/flowing == 1) must have at least one point;
// - no field used by the fit may be NaN or infinite at a flowing-layer point, with one documented
//   exception: where a constituent is absent (φ^ν = 0 and ρ^ν = 0) its velocity and percolation
//   velocity are undefined (NaN by the format's convention) and the point simply carries no
//   residual for that constituent.
// Block fields are only checked for their shapes: a short block sees the bed's edge elsewhere than
// the whole window (its own flowing layer differs), so a block's field may be undefined (NaN, e.g.
// a gradient next to an empty point) at a point of the window's layer. The bootstrap then
// averages over the drawn blocks defined there; `block_undefined` of `block_values` counts them.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

namespace tumbler::fit {

class FieldsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The format major version this reader understands.
inline constexpr int kFieldsFormatMajor = 1;

// Fields of one constituent over the grid (S points; vectors as 3 per point, x y z).
struct ConstituentFields {
  std::string name;
  std::vector<double> phi;         // φ^ν
  std::vector<double> w;           // u_n^ν − u_n
  std::vector<double> Phi_k;       // Φ_k^ν
  std::vector<double> Phi_g;       // Φ_g^ν
  std::vector<double> density;     // ρ^ν (window only; empty in blocks)
  std::vector<double> velocity;    // u^ν, 3 per point (window only)
};

struct FieldSet {
  std::vector<ConstituentFields> constituents;
};

struct FieldsData {
  std::string path;
  int version_major = 0, version_minor = 0;
  std::string coordinates;             // "xz" or "xyz" (attribute /grid@coordinates; "xz" if absent)
  std::vector<unsigned long long> shape;  // S, e.g. {nz, nx}
  std::size_t n_points = 0;            // product of shape
  std::vector<double> x, y, z;         // grid coordinates (y empty in xz)
  std::vector<int> flowing;            // per point, 0/1
  std::vector<double> bulk_density;    // ρ
  std::vector<double> bulk_velocity;   // u, 3 per point
  FieldSet window;                     // the whole time window
  int block_count = 0;                 // /blocks@count (0 when absent)
  std::vector<FieldSet> blocks;        // block_count entries
  std::string blocks_note;             // why there are no blocks, when there are none
  std::size_t block_values = 0;        // (block, constituent, flowing point) triples
  std::size_t block_undefined = 0;     // of which not defined (block_value_defined false)
};

// Whether block fields of constituent c are usable at point p: φ, Φ_k, Φ_g finite, and u_n^ν − u_n
// finite where the constituent is present.
bool block_value_defined(const ConstituentFields& c, std::size_t p);

// Loads and validates `path`; throws FieldsError.
FieldsData load_fields(const std::string& path);

// Grid index → (x, z) (and y in 3D) for messages: "x = 1.25, z = -3.5".
std::string point_label(const FieldsData& f, std::size_t point);

}  // namespace tumbler::fit
