// The coarse-graining run (coarse_grain.hpp).
#include "coarse_grain.hpp"

#include "errors.hpp"
#include "h5io.hpp"
#include "segregation.hpp"
#include "trajectory.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <future>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <unistd.h>

namespace tumbler::cg {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Frames per batch: one hyperslab read per dataset per batch.
constexpr std::int64_t kBatch = 64;
// Chunks of a batch summed separately (and in parallel); only while they stay small (doubles).
constexpr int kSlots = 8;
constexpr std::size_t kMaxPrivateDoubles = std::size_t{64} << 20;

struct Segment {
  int block = 0, half = 0;
  Sums sums;
};

// The constituents: every bulk (non-fixed) species, in file order.
Constituents constituents_of(const TrajectoryMeta& m, std::vector<int>& of_species) {
  Constituents c;
  of_species.assign(m.species_name.size(), -1);
  for (std::size_t s = 0; s < m.species_name.size(); ++s)
    if (!m.species_fixed[s]) {
      of_species[s] = static_cast<int>(c.names.size());
      c.names.push_back(m.species_name[s]);
      c.material_density.push_back(m.species_density[s]);
    }
  for (const auto& n : c.names)
    if (n == "bulk") throw InputError("trajectory '" + m.path + "': a bulk species is named \"bulk\", which cgtool reserves");
  return c;
}

// The requested fields; the default (all) drops the contact fields when the file has none.
std::vector<std::string> requested_fields(const Options& o, const TrajectoryMeta& m, std::vector<std::string>& notes) {
  std::vector<std::string> req;
  if (o.fields_given) {
    req = o.fields;
    if (!m.contacts_written)
      for (const auto& f : req)
        if (needs_contacts(f))
          throw InputError("field '" + f + "' needs contact stress, but trajectory '" + m.path +
                           "' has /contacts@written = 0 (its scene set output.contacts = false); "
                           "allowed fields without contacts: density, volume_fraction, solid_fraction, momentum, "
                           "velocity, kinetic_stress, normal, sigma_n_kinetic, grad_n_sigma_n_kinetic, g_n, "
                           "percolation_velocity, flowing, segregation");
    return req;
  }
  for (const auto& f : all_field_names())
    if (m.contacts_written || !needs_contacts(f)) req.push_back(f);
  if (!m.contacts_written)
    notes.push_back("'" + m.path + "' has no contacts (/contacts@written = 0): contact-stress fields and Phi are skipped");
  return req;
}

void progress_line(std::int64_t done, std::int64_t total, double elapsed, bool final) {
  const double eta = done > 0 ? elapsed * static_cast<double>(total - done) / static_cast<double>(done) : 0.0;
  // On a terminal the line is rewritten in place; in a log, one line every update.
  static const bool tty = isatty(fileno(stderr)) != 0;
  std::fprintf(stderr, "%stumbler-cg: %lld/%lld frames (%.1f %%), %.1f s elapsed, ETA %.0f s%s", tty ? "\r" : "",
               static_cast<long long>(done), static_cast<long long>(total),
               total > 0 ? 100.0 * static_cast<double>(done) / static_cast<double>(total) : 100.0, elapsed, eta,
               final || !tty ? "\n" : "   ");
  std::fflush(stderr);
}


// The frames to process: [f0, f1) of the window, every stride-th (nw of them), n in all (n > nw
// when the benchmark cycles), their time blocks and half rotations.
struct Plan {
  std::int64_t f0 = 0, stride = 1, nw = 0, n = 0;
  int blocks = 0, n_halves = 1;
  bool rotating = false;
  double t_a = 0, window_span = 0, half_T = 0, eps = 0;

  int block_of(std::int64_t q) const { return blocks > 0 ? static_cast<int>(q * blocks / n) : 0; }
  int half_of(double t) const {
    if (!rotating) return 0;
    return std::min(n_halves - 1, static_cast<int>(std::floor((t - t_a + eps) / half_T)));
  }
  // Frames of the batch starting at q: one time block, one cycle through the window.
  std::int64_t batch_size(std::int64_t q) const {
    const int b = block_of(q);
    std::int64_t count = std::min({kBatch, n - q, nw - q % nw});
    while (count > 1 && block_of(q + count - 1) != b) --count;
    return count;
  }
};

Plan plan_frames(const TrajectoryReader& reader, const Resolved& rs, const Options& opt, std::int64_t cycle_to) {
  const TrajectoryMeta& m = reader.meta();
  Plan p;
  p.eps = window_tolerance(rs.t_start, rs.t_end);
  p.f0 = reader.first_frame_at_or_after(rs.t_start - p.eps);
  const std::int64_t f1 = reader.first_frame_at_or_after(rs.t_end + p.eps);
  p.stride = opt.stride;
  p.nw = f1 > p.f0 ? (f1 - p.f0 + p.stride - 1) / p.stride : 0;
  p.n = std::max(p.nw, cycle_to);
  if (p.nw == 0 && m.version_major >= 2)
    throw InputError(window_refused(m, rs.t_start, rs.t_end,
                                    m.with_contacts ? "holds no particle frame with a contact frame of the same step"
                                                    : "holds no particle frame"));
  if (p.nw == 0)
    throw InputError("window [" + std::to_string(rs.t_start) + ", " + std::to_string(rs.t_end) + "] holds no frame of '" +
                     m.path + "'");
  if (opt.blocks > p.n)
    throw InputError("blocks = " + std::to_string(opt.blocks) + ": allowed 0 .. " + std::to_string(p.n) +
                     " (the number of frames in the window)");
  p.blocks = opt.blocks;
  p.t_a = reader.frame_time(p.f0);
  const double t_b = reader.frame_time(p.f0 + (p.nw - 1) * p.stride);
  p.rotating = std::abs(m.wall_omega) > 0;
  p.half_T = p.rotating ? std::numbers::pi / std::abs(m.wall_omega) : 0.0;
  // Each frame used stands for the time to the next one used (the spacing of the CG's frames).
  p.window_span = (t_b - p.t_a) + static_cast<double>(p.stride) * m.frame_interval;
  const double span = p.window_span * static_cast<double>(p.n) / static_cast<double>(p.nw);
  // A last partial half rotation counts if at least 99.9 % complete.
  p.n_halves = p.rotating ? std::max(1, static_cast<int>(std::floor(span / p.half_T + 1e-3))) : 1;
  return p;
}

// Which sums every time segment carries.
struct SumsShape {
  int nc = 0;
  std::size_t G = 0;
  bool mom = false, kin = false, con = false;
  void allocate(Sums& s) const { s.allocate(nc, G, mom, kin, con); }
};

// Stream the planned frames: reading runs one batch ahead on its own thread; the frames of a
// batch are coarse-grained in parallel into thread-private sums (static schedule:
// deterministic for a thread count), which are added to the batch's (block, half) segment.
std::vector<Segment> stream_frames(const TrajectoryReader& reader, const Plan& plan, const Depositor& dep,
                                   const SumsShape& shape, int threads, bool progress,
                                   std::map<std::string, double>& stages) {
  const TrajectoryMeta& m = reader.meta();
  const std::size_t per_set = shape.G * shape.nc * (1 + (shape.mom ? 3 : 0) + (shape.kin ? 6 : 0) + (shape.con ? 9 : 0));
  // Frames of a sub-batch are split into up to kSlots fixed chunks, each summed into its own slot
  // and taken by whichever thread is free (dynamic: a thread that gets less CPU from the machine
  // does not hold the others up); the slots are added in a fixed order, so the result does not
  // depend on which thread did what. Slots only while they stay small.
  const int nslots = threads > 1 && per_set * kSlots <= kMaxPrivateDoubles ? kSlots : 1;
  std::vector<Sums> priv(nslots);
  for (auto& s : priv) shape.allocate(s);
  std::vector<Segment> segments;
  double t_read = 0, t_wait = 0, t_part = 0, t_cont = 0, t_reduce = 0;
  auto last_progress = Clock::now();
  const auto t_stream = Clock::now();
  auto read_batch = [&](std::int64_t q, FrameBatch* out) {
    h5io::silence_errors();  // per thread
    const auto ta = Clock::now();
    reader.read(plan.f0 + (q % plan.nw) * plan.stride, plan.batch_size(q), plan.stride, shape.con, *out);
    for (double& t : out->time) t += static_cast<double>(q / plan.nw) * plan.window_span;
    return since(ta);
  };
  FrameBatch buf[2];
  int cur = 0;
  t_read += read_batch(0, &buf[0]);
  const std::size_t nb = static_cast<std::size_t>(m.n_bulk);
  for (std::int64_t q = 0; q < plan.n;) {
    const std::int64_t count = buf[cur].count, q_next = q + count;
    std::future<double> ahead;
    if (q_next < plan.n) ahead = std::async(std::launch::async, read_batch, q_next, &buf[1 - cur]);
    const FrameBatch& batch = buf[cur];
    const int b = plan.block_of(q);
    for (std::int64_t s0 = 0; s0 < count;) {  // sub-batches of one half rotation
      const int h = plan.half_of(batch.time[s0]);
      std::int64_t s1 = s0 + 1;
      while (s1 < count && plan.half_of(batch.time[s1]) == h) ++s1;
      if (segments.empty() || segments.back().block != b || segments.back().half != h) {
        segments.push_back(Segment{b, h, {}});
        shape.allocate(segments.back().sums);
      }
      const int ns = static_cast<int>(std::min<std::int64_t>(nslots, s1 - s0));
      for (int c = 0; c < ns; ++c) priv[c].zero();
      double part = 0, cont = 0;
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1) reduction(+ : part, cont) if (ns > 1)
      for (int c = 0; c < ns; ++c) {
        Sums& sm = priv[c];
        for (std::int64_t k = s0 + (s1 - s0) * c / ns; k < s0 + (s1 - s0) * (c + 1) / ns; ++k) {
          const double* x = batch.position.data() + 3 * nb * k;
          const auto ta = Clock::now();
          dep.add_particles(x, batch.velocity.data() + 3 * nb * k, sm);
          const auto tb = Clock::now();
          const std::int64_t r0 = batch.row0[k];
          if (shape.con)
            dep.add_contacts(x, batch.ci.data() + r0, batch.cj.data() + r0, batch.point.data() + 3 * r0,
                             batch.force.data() + 3 * r0, static_cast<std::size_t>(batch.row0[k + 1] - r0), sm);
          part += std::chrono::duration<double>(tb - ta).count();
          cont += since(tb);
          const double t = batch.time[k];
          sm.t_first = sm.frames > 0 ? std::min(sm.t_first, t) : t;
          sm.t_last = sm.frames > 0 ? std::max(sm.t_last, t) : t;
          ++sm.frames;
        }
      }
      t_part += part;
      t_cont += cont;
      const auto tr = Clock::now();
      for (int c = 0; c < ns; ++c) segments.back().sums.add(priv[c]);
      t_reduce += since(tr);
      s0 = s1;
    }
    q = q_next;
    if (ahead.valid()) {
      const auto tw = Clock::now();
      t_read += ahead.get();
      t_wait += since(tw);
      cur = 1 - cur;
    }
    if (progress && since(last_progress) > 2.0) {
      progress_line(q, plan.n, since(t_stream), false);
      last_progress = Clock::now();
    }
  }
  if (progress) progress_line(plan.n, plan.n, since(t_stream), true);
  stages["read"] = t_read;
  stages["read_wait"] = t_wait;
  stages["particles"] = t_part;
  stages["contacts"] = t_cont;
  stages["reduce"] = t_reduce;
  stages["stream"] = since(t_stream);
  return segments;
}

// S for each half rotation from its summed density and momentum.
void segregation_per_half(const std::vector<Sums>& halves, bool rotating, RunResult& r) {
  const int nc = static_cast<int>(r.constituents.names.size());
  const std::size_t G = r.grid.size();
  int ref = 0;
  for (int c = 0; c < nc; ++c)
    if (r.constituents.names[c] == "spheres") ref = c;
  std::vector<double> Ss;
  for (const Sums& hs : halves) {
    if (hs.frames == 0) continue;
    std::vector<std::vector<double>> rho(nc, std::vector<double>(G));
    std::vector<double> u(3 * G, std::numeric_limits<double>::quiet_NaN());
    for (int c = 0; c < nc; ++c)
      for (std::size_t k = 0; k < G; ++k) rho[c][k] = hs.rho[c * G + k];
    for (std::size_t k = 0; k < G; ++k) {
      double rb = 0, p[3] = {0, 0, 0};
      for (int c = 0; c < nc; ++c) {
        rb += hs.rho[c * G + k];
        for (int a = 0; a < 3; ++a) p[a] += hs.mom[3 * (c * G + k) + a];
      }
      if (rb > 0)
        for (int a = 0; a < 3; ++a) u[3 * k + a] = p[a] / rb;
    }
    const SegregationResult sr = segregation_index(r.grid, rho, u, ref, rotating);
    r.halves.push_back(HalfRotation{hs.t_first, hs.t_last, hs.frames, sr.S, sr.M});
    Ss.push_back(sr.S);
  }
  mean_sem(Ss, r.S_mean, r.S_sem);
}

}  // namespace

RunResult coarse_grain(const std::string& input, const Options& o, int threads, bool progress, std::int64_t cycle_to) {
  const auto t_run = Clock::now();
  RunResult r;
  r.input = input;
  r.threads = std::max(1, threads);

  // Open and check the trajectory, resolve the options against it.
  auto t0 = Clock::now();
  TrajectoryReader reader(input);
  const TrajectoryMeta& m = reader.meta();
  std::vector<int> con_of_species;
  r.constituents = constituents_of(m, con_of_species);
  r.gravity = m.gravity;
  r.options = o;
  r.options.fields = requested_fields(o, m, r.notes);
  r.needs = resolve_fields(r.options.fields);
  if (r.needs.contact && !m.contacts_written)
    throw InputError("contact stress needs contacts, but '" + m.path + "' has /contacts@written = 0");
  reader.select_frames(r.needs.contact);
  r.resolved = resolve(r.options, m, m.cover_first, m.cover_last);
  r.options_toml = options_toml(r.options, r.resolved);
  const Resolved& rs = r.resolved;
  r.grid = Grid::make(rs.nx, rs.ny, rs.nz, rs.x_min, rs.x_max, rs.y_min, rs.y_max, rs.z_min, rs.z_max, r.options.xyz);
  const Plan plan = plan_frames(reader, rs, r.options, cycle_to);
  r.stage_seconds["open"] = since(t0);

  // Stream the frames into time segments.
  const Kernel kernel(r.options.kernel, r.options.width, r.options.xyz ? 3 : 2);
  const Depositor dep(r.grid, kernel, m, con_of_species);
  const SumsShape shape{static_cast<int>(r.constituents.names.size()), r.grid.size(), r.needs.momentum,
                        r.needs.kinetic, r.needs.contact};
  std::vector<Segment> segments = stream_frames(reader, plan, dep, shape, r.threads, progress, r.stage_seconds);
  r.frames = plan.n;
  r.window_frames = plan.nw;

  // Sum the segments into the whole window, the blocks and the half rotations; derive.
  t0 = Clock::now();
  Sums total;
  shape.allocate(total);
  std::vector<Sums> blocks(plan.blocks), halves(plan.n_halves);
  for (auto& s : blocks) shape.allocate(s);
  const bool want_S = r.needs.fields.count("segregation") > 0;
  for (auto& s : halves)
    if (want_S) s.allocate(shape.nc, shape.G, true, false, false);
  for (const Segment& s : segments) {
    total.add(s.sums);
    if (plan.blocks > 0) blocks[s.block].add(s.sums);
    if (want_S) halves[s.half].add_density_momentum(s.sums);
  }
  segments.clear();
  r.total = derive(total, r.grid, r.constituents, m.gravity, r.needs);
  for (const Sums& s : blocks) r.blocks.push_back(derive(s, r.grid, r.constituents, m.gravity, r.needs));
  if (want_S) segregation_per_half(halves, plan.rotating, r);
  r.stage_seconds["derive"] = since(t0);
  r.seconds = since(t_run);
  return r;
}

}  // namespace tumbler::cg
