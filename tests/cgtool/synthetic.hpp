// Synthetic trajectory files for the cgtool tests: the documented schema
// (docs/trajectory-format.md) written with fixed-size datasets, from frames given in memory.
// Format 1.x: every frame holds particles and contacts. Format 2.x: a particle stream and a
// contact stream with frames of their own, matched by step (a frame's step is its time / dt,
// rounded).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace cgtest {

using V3 = std::array<double, 3>;

struct Contact {
  int i = 0, j = 0;
  V3 point{}, force{};
};

struct Frame {
  double time = 0;
  std::vector<V3> x, v;
  std::vector<Contact> contacts;
};

struct Scene {
  std::vector<std::string> species{"spheres", "spheroids", "wall"};
  std::vector<double> species_mass{1.0, 1.0, 0.125};
  std::vector<double> species_density{6.0 / 3.141592653589793, 6.0 / 3.141592653589793, 6.0 / 3.141592653589793};
  std::vector<int> species_fixed{0, 0, 1};
  std::vector<int> bulk_species;  // per bulk particle
  std::vector<double> bulk_mass;  // per bulk particle
  int n_fixed = 0;
  V3 lo{-6, 0, -6}, edges{12, 3, 12};
  std::array<bool, 3> periodic{false, true, false};
  V3 gravity{0, 0, -1};
  double dt = 1e-3, omega = 0, drum_radius = 0, output_interval = 0.01;
  double contact_interval = 0.01;  // 2.x: /contacts@interval (/particles/bulk@interval = output_interval)
  std::string kind = "box";
  std::array<int, 2> version{1, 0};
  bool contacts_written = true;
  // Killed-writer cases (docs/trajectory-format.md "Complete frames"):
  int short_contact_time = 0;        // /contacts/step and /time this many entries short (rule 1)
  int short_contact_rows = 0;        // the contact row datasets this many rows short (2.x rule 1)
  bool unindexed_last_frame = false;  // positions chunked per frame, the last chunk never written (rule 2)
};

// 1.x: every frame with its particles and contacts. 2.x: the frames are both the particle and
// the contact stream (the contact stream has no frames when !contacts_written).
void write_trajectory(const std::string& path, const Scene& s, const std::vector<Frame>& frames);
// 2.x: the particle stream's frames (their contacts unused) and the contact stream's (only
// their time and contacts used).
void write_trajectory(const std::string& path, const Scene& s, const std::vector<Frame>& particle_frames,
                      const std::vector<Frame>& contact_frames);

// A fresh directory under the build tree for one test.
std::string temp_dir(const std::string& name);

}  // namespace cgtest
