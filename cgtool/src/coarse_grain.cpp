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
// Thread-private sums are used only when they stay small (doubles per thread).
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

}  // namespace

RunResult coarse_grain(const std::string& input, const Options& o, int threads, bool progress, std::int64_t cycle_to) {
  const auto t_run = Clock::now();
  RunResult r;
  r.input = input;
  r.options = o;
  r.threads = std::max(1, threads);

  // Open and check.
  auto t0 = Clock::now();
  TrajectoryReader reader(input);
  const TrajectoryMeta& m = reader.meta();
  std::vector<int> con_of_species;
  r.constituents = constituents_of(m, con_of_species);
  r.gravity = m.gravity;
  Options opt = o;
  opt.fields = requested_fields(o, m, r.notes);
  r.needs = resolve_fields(opt.fields);
  if (r.needs.contact && !m.contacts_written)
    throw InputError("contact stress needs contacts, but '" + m.path + "' has /contacts@written = 0");
  r.resolved = resolve(opt, m, reader.frame_time(0), reader.frame_time(m.frames - 1));
  r.options = opt;
  r.options_toml = options_toml(opt, r.resolved);
  const Resolved& rs = r.resolved;
  r.grid = Grid::make(rs.nx, rs.ny, rs.nz, rs.x_min, rs.x_max, rs.y_min, rs.y_max, rs.z_min, rs.z_max, opt.xyz);

  // Plan the frames: [f0, f1) in the window, every stride-th.
  const double eps = 1e-9 * std::max({1.0, std::abs(rs.t_start), std::abs(rs.t_end)});
  const std::int64_t f0 = reader.first_frame_at_or_after(rs.t_start - eps);
  const std::int64_t f1 = reader.first_frame_at_or_after(rs.t_end + eps);
  const std::int64_t stride = opt.stride;
  const std::int64_t nw = f1 > f0 ? (f1 - f0 + stride - 1) / stride : 0;  // frames in the window
  const std::int64_t n = std::max(nw, cycle_to);                           // frames processed
  if (nw == 0)
    throw InputError("window [" + std::to_string(rs.t_start) + ", " + std::to_string(rs.t_end) + "] holds no frame of '" +
                     m.path + "'");
  if (opt.blocks > n)
    throw InputError("blocks = " + std::to_string(opt.blocks) + ": allowed 0 .. " + std::to_string(n) +
                     " (the number of frames in the window)");
  const double t_a = reader.frame_time(f0), t_b = reader.frame_time(f0 + (nw - 1) * stride);
  const bool rotating = std::abs(m.wall_omega) > 0;
  const double half_T = rotating ? std::numbers::pi / std::abs(m.wall_omega) : 0.0;
  const double window_span = (t_b - t_a) + stride * m.output_interval;
  const double span = window_span * static_cast<double>(n) / static_cast<double>(nw);
  const int n_halves = rotating ? std::max(1, static_cast<int>(std::floor(span / half_T + 1e-3))) : 1;
  auto half_of = [&](double t) {
    if (!rotating) return 0;
    return std::min(n_halves - 1, static_cast<int>(std::floor((t - t_a + eps) / half_T)));
  };
  auto block_of = [&](std::int64_t q) { return opt.blocks > 0 ? static_cast<int>(q * opt.blocks / n) : 0; };
  r.stage_seconds["open"] = since(t0);

  // Stream.
  Kernel kernel(opt.kernel, opt.width, opt.xyz ? 3 : 2);
  Depositor dep(r.grid, kernel, m, con_of_species);
  const int nc = static_cast<int>(r.constituents.names.size());
  const std::size_t G = r.grid.size();
  const bool mom = r.needs.momentum, kin = r.needs.kinetic, con = r.needs.contact;
  const std::size_t per_set = G * nc * (1 + (mom || kin ? 3 : 0) + (kin ? 6 : 0) + (con ? 9 : 0));
  const int nthreads = per_set * r.threads <= kMaxPrivateDoubles ? r.threads : 1;
  std::vector<Sums> priv(nthreads);
  for (auto& s : priv) s.allocate(nc, G, mom, kin, con);
  std::vector<Segment> segments;
  double t_read = 0, t_wait = 0, t_part = 0, t_cont = 0, t_reduce = 0;
  auto last_progress = Clock::now();
  const auto t_stream = Clock::now();
  // Batches: consecutive selected frames of one time block and one cycle through the window.
  auto batch_size = [&](std::int64_t q) {
    const int b = block_of(q);
    std::int64_t count = std::min({kBatch, n - q, nw - q % nw});
    while (count > 1 && block_of(q + count - 1) != b) --count;
    return count;
  };
  // Reading runs one batch ahead of the coarse graining, on its own thread.
  auto read_batch = [&](std::int64_t q, FrameBatch* out) {
    h5io::silence_errors();
    const auto ta = Clock::now();
    reader.read(f0 + (q % nw) * stride, batch_size(q), stride, con, *out);
    for (double& t : out->time) t += static_cast<double>(q / nw) * window_span;
    return since(ta);
  };
  FrameBatch buf[2];
  int cur = 0;
  t_read += read_batch(0, &buf[0]);
  std::int64_t q = 0;
  while (q < n) {
    const std::int64_t count = buf[cur].count, q_next = q + count;
    std::future<double> ahead;
    if (q_next < n) ahead = std::async(std::launch::async, read_batch, q_next, &buf[1 - cur]);
    const FrameBatch& batch = buf[cur];
    const int b = block_of(q);
    // Sub-batches of one half rotation, each into its (block, half) segment.
    for (std::int64_t s0 = 0; s0 < count;) {
      const int h = half_of(batch.time[s0]);
      std::int64_t s1 = s0 + 1;
      while (s1 < count && half_of(batch.time[s1]) == h) ++s1;
      if (segments.empty() || segments.back().block != b || segments.back().half != h) {
        segments.push_back(Segment{b, h, {}});
        segments.back().sums.allocate(nc, G, mom, kin, con);
      }
      Sums& seg = segments.back().sums;
      // Frames in parallel into private sums (static schedule: deterministic for a thread count).
      const int nt = static_cast<int>(std::min<std::int64_t>(nthreads, s1 - s0));
      for (int t = 0; t < nt; ++t) priv[t].zero();
      double part = 0, cont = 0;
#pragma omp parallel for num_threads(nt) schedule(static) reduction(+ : part, cont) if (nt > 1)
      for (std::int64_t k = s0; k < s1; ++k) {
        Sums& sm = priv[omp_get_thread_num()];
        const std::size_t nb = static_cast<std::size_t>(m.n_bulk);
        const auto ta = Clock::now();
        dep.add_particles(batch.position.data() + 3 * nb * k, batch.velocity.data() + 3 * nb * k, sm);
        const auto tb = Clock::now();
        if (con)
          dep.add_contacts(batch.position.data() + 3 * nb * k, batch.ci.data() + batch.row0[k],
                           batch.cj.data() + batch.row0[k], batch.point.data() + 3 * batch.row0[k],
                           batch.force.data() + 3 * batch.row0[k],
                           static_cast<std::size_t>(batch.row0[k + 1] - batch.row0[k]), sm);
        part += std::chrono::duration<double>(tb - ta).count();
        cont += since(tb);
        const double t = batch.time[k];
        sm.t_first = sm.frames > 0 ? std::min(sm.t_first, t) : t;
        sm.t_last = sm.frames > 0 ? std::max(sm.t_last, t) : t;
        ++sm.frames;
      }
      t_part += part;
      t_cont += cont;
      t0 = Clock::now();
      for (int t = 0; t < nt; ++t) seg.add(priv[t]);
      t_reduce += since(t0);
      s0 = s1;
    }
    q = q_next;
    if (ahead.valid()) {
      t0 = Clock::now();
      t_read += ahead.get();
      t_wait += since(t0);
      cur = 1 - cur;
    }
    if (progress && since(last_progress) > 2.0) {
      progress_line(q, n, since(t_stream), false);
      last_progress = Clock::now();
    }
  }
  if (progress) progress_line(n, n, since(t_stream), true);
  r.frames = n;
  r.window_frames = nw;
  r.stage_seconds["read"] = t_read;
  r.stage_seconds["read_wait"] = t_wait;
  r.stage_seconds["particles"] = t_part;
  r.stage_seconds["contacts"] = t_cont;
  r.stage_seconds["reduce"] = t_reduce;
  r.stage_seconds["stream"] = since(t_stream);

  // Sum the segments: the whole window, the blocks, the half rotations.
  t0 = Clock::now();
  Sums total;
  total.allocate(nc, G, mom, kin, con);
  std::vector<Sums> blocks(opt.blocks), halves(n_halves);
  for (auto& s : blocks) s.allocate(nc, G, mom, kin, con);
  const bool want_S = r.needs.fields.count("segregation") > 0;
  for (auto& s : halves)
    if (want_S) s.allocate(nc, G, true, false, false);
  for (const Segment& s : segments) {
    total.add(s.sums);
    if (opt.blocks > 0) blocks[s.block].add(s.sums);
    if (want_S) {
      Sums& hs = halves[s.half];
      for (std::size_t k = 0; k < hs.rho.size(); ++k) hs.rho[k] += s.sums.rho[k];
      for (std::size_t k = 0; k < hs.mom.size(); ++k) hs.mom[k] += s.sums.mom[k];
      hs.t_first = hs.frames > 0 ? std::min(hs.t_first, s.sums.t_first) : s.sums.t_first;
      hs.t_last = hs.frames > 0 ? std::max(hs.t_last, s.sums.t_last) : s.sums.t_last;
      hs.frames += s.sums.frames;
    }
  }
  segments.clear();
  r.total = derive(total, r.grid, r.constituents, m.gravity, r.needs);
  for (const Sums& s : blocks) r.blocks.push_back(derive(s, r.grid, r.constituents, m.gravity, r.needs));
  r.stage_seconds["derive"] = since(t0);

  // Segregation index per half rotation.
  if (want_S) {
    int ref = 0;
    for (int c = 0; c < nc; ++c)
      if (r.constituents.names[c] == "spheres") ref = c;
    std::vector<double> Ss;
    for (const Sums& hs : halves) {
      HalfRotation hr;
      hr.t_start = hs.t_first;
      hr.t_end = hs.t_last;
      hr.frames = hs.frames;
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
      SegregationResult sr = segregation_index(r.grid, rho, u, ref, rotating);
      hr.S = sr.S;
      hr.M = sr.M;
      Ss.push_back(sr.S);
      r.halves.push_back(hr);
    }
    mean_sem(Ss, r.S_mean, r.S_sem);
  }
  r.seconds = since(t_run);
  return r;
}

}  // namespace tumbler::cg
