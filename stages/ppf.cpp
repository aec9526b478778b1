#include "stages/ppf.hpp"

#include <tbb/parallel_for.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <unordered_map>

#include "stages/point_index.hpp"

namespace binpick {

std::vector<int> voxelSample(const Cloud& cloud, const NormalCloud& normals, double step) {
  std::unordered_map<std::uint64_t, std::pair<int, double>> best;
  best.reserve(cloud.size() / 4 + 1);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    const auto& n = normals[i];
    if (!pcl::isFinite(p) || !std::isfinite(n.normal_x) || !std::isfinite(n.normal_y) ||
        !std::isfinite(n.normal_z))
      continue;
    const Eigen::Vector3d q = p.getVector3fMap().cast<double>() / step;
    const Eigen::Vector3d f = q.array().floor();
    const auto key =
        (static_cast<std::uint64_t>(static_cast<std::int64_t>(f.x()) & 0x1fffff) << 42) |
        (static_cast<std::uint64_t>(static_cast<std::int64_t>(f.y()) & 0x1fffff) << 21) |
        (static_cast<std::uint64_t>(static_cast<std::int64_t>(f.z()) & 0x1fffff));
    const double d = (q - f - Eigen::Vector3d::Constant(0.5)).squaredNorm();
    auto [it, inserted] = best.try_emplace(key, static_cast<int>(i), d);
    if (!inserted && d < it->second.second) it->second = {static_cast<int>(i), d};
  }
  std::vector<int> out;
  out.reserve(best.size());
  for (const auto& kv : best) out.push_back(kv.second.first);
  std::sort(out.begin(), out.end());  // deterministic order
  return out;
}

namespace {
constexpr double kTwoPi = 2.0 * 3.14159265358979323846;

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

/// Drost et al. eq. 1: F = (|d|, angle(n1, d), angle(n2, d), angle(n1, n2)).
Eigen::Vector4d feature(const Eigen::Vector3d& p1, const Eigen::Vector3d& n1,
                        const Eigen::Vector3d& p2, const Eigen::Vector3d& n2) {
  const Eigen::Vector3d d = p2 - p1;
  return {d.norm(), angleBetween(n1, d), angleBetween(n2, d), angleBetween(n1, n2)};
}

/// The angle between two lines (directions of either sign), in [0, pi/2].
double lineAngle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), std::abs(a.dot(b)));
}

/// Surface-to-boundary feature (Choi, Taguchi, Tuzel, Liu, Ramalingam 2012, "Voting-based pose
/// estimation for robotic assembly using a 3D sensor", sec. III-B): eq. 1 with the second
/// point's normal replaced by its line direction t2, whose sign carries no meaning, so its two
/// angles are between lines: (|d|, angle(n1, d), line angle(t2, d), line angle(n1, t2)).
Eigen::Vector4d boundaryFeature(const Eigen::Vector3d& p1, const Eigen::Vector3d& n1,
                                const Eigen::Vector3d& p2, const Eigen::Vector3d& t2) {
  const Eigen::Vector3d d = p2 - p1;
  return {d.norm(), angleBetween(n1, d), lineAngle(t2, d), lineAngle(n1, t2)};
}

/// Moves p to the origin and turns n onto +x (Drost et al. sec. 3.3).
Eigen::Isometry3d toLocal(const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond::FromTwoVectors(n, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = -(T.linear() * p);
  return T;
}

/// Angle of a point about +x after toLocal.
double alphaOf(const Eigen::Isometry3d& T, const Eigen::Vector3d& q) {
  const Eigen::Vector3d l = T * q;
  return std::atan2(l.z(), l.y());
}

/// Fine step of an angle in [-pi, pi) (alpha_steps over 2 pi), in [0, steps).
int alphaStep(double alpha, int steps) {
  int a = static_cast<int>(std::floor((alpha + kTwoPi / 2) / kTwoPi * steps));
  if (a >= steps) a -= steps;
  if (a < 0) a += steps;
  return a;
}

/// The feature's own cell, plus the nearer neighbour along the distance, and with `angles`
/// along each angle too, whose value lies within a third of a step of the border (Vidal et al.
/// 2018, sec. 3.2): up to 2 cells, or 16.
int neighbourCells(const PpfModel& m, const Eigen::Vector4d& f, double astep, bool angles,
                   long* cells) {
  int idx[4][2];
  int count[4];
  const double v[4] = {f[0] / m.distance_step, f[1] / astep, f[2] / astep, f[3] / astep};
  for (int k = 0; k < 4; ++k) {
    const double fl = std::floor(v[k]);
    const double frac = v[k] - fl;
    idx[k][0] = static_cast<int>(fl);
    count[k] = 1;
    if (k > 0 && !angles) continue;
    if (frac < 1.0 / 3.0 && idx[k][0] > 0)
      idx[k][count[k]++] = idx[k][0] - 1;
    else if (frac > 2.0 / 3.0)
      idx[k][count[k]++] = idx[k][0] + 1;
  }
  int n = 0;
  for (int a = 0; a < count[0]; ++a)
    for (int b = 0; b < count[1]; ++b)
      for (int c = 0; c < count[2]; ++c)
        for (int d = 0; d < count[3]; ++d) {
          const long cell = m.cellOf(idx[0][a], idx[1][b], idx[2][c], idx[3][d]);
          if (cell >= 0) cells[n++] = cell;
        }
  return n;
}
/// The pairs (r, i) of `refs` model reference points and `seconds` second points, in cells:
/// feature(r, i) is the pair's feature (nullopt: no pair), alpha(r, i) its angle about the
/// reference normal. Two passes (count, then place) fill each cell's run in pair order.
template <class Feature, class Alpha>
void fillTable(const PpfModel& m, std::size_t refs, std::size_t seconds, const Feature& feature,
               const Alpha& alpha, std::vector<std::uint32_t>& first,
               std::vector<PpfModel::Entry>& entries, std::vector<std::uint32_t>& pairs) {
  const double astep = kTwoPi / m.angle_bins;
  const std::size_t cells = static_cast<std::size_t>(m.distance_cells) *
                            static_cast<std::size_t>(m.angle_cells * m.angle_cells * m.angle_cells);
  std::vector<std::int32_t> cell_of(refs * seconds, -1);  // pair -> cell
  first.assign(cells + 1, 0);
  for (std::size_t r = 0; r < refs; ++r)
    for (std::size_t i = 0; i < seconds; ++i) {
      const std::optional<Eigen::Vector4d> f = feature(r, i);
      if (!f) continue;
      const long c =
          m.cellOf(static_cast<int>((*f)[0] / m.distance_step), static_cast<int>((*f)[1] / astep),
                   static_cast<int>((*f)[2] / astep), static_cast<int>((*f)[3] / astep));
      cell_of[r * seconds + i] = static_cast<std::int32_t>(c);
      if (c >= 0) ++first[static_cast<std::size_t>(c) + 1];
    }
  for (std::size_t c = 0; c < cells; ++c) first[c + 1] += first[c];
  entries.resize(first[cells]);
  std::vector<std::uint32_t> fill(first.begin(), first.end() - 1);
  for (std::size_t r = 0; r < refs; ++r)
    for (std::size_t i = 0; i < seconds; ++i) {
      const std::int32_t c = cell_of[r * seconds + i];
      if (c < 0) continue;
      entries[fill[static_cast<std::size_t>(c)]++] = {
          static_cast<std::uint32_t>(r * static_cast<std::size_t>(m.angle_bins)),
          static_cast<std::uint16_t>(alphaStep(alpha(r, i), m.alpha_steps))};
    }
  // Pairs of one reference point in one cell whose alphas share a bin vote into the same
  // accumulator cell, or into two neighbouring ones when a scene pair's alpha puts a bin border
  // between them: those of the smallest and the largest alpha of the run. The voting counts one
  // vote per scene pair and accumulator cell, so those two cast exactly the votes of them all.
  pairs.assign(cells, 0);
  std::size_t kept = 0;
  for (std::size_t c = 0; c < cells; ++c) {
    const std::uint32_t b = first[c], e = first[c + 1];
    pairs[c] = e - b;
    first[c] = static_cast<std::uint32_t>(kept);
    std::sort(entries.begin() + b, entries.begin() + e,
              [](const PpfModel::Entry& x, const PpfModel::Entry& y) {
                return x.cell != y.cell ? x.cell < y.cell : x.alpha < y.alpha;
              });
    for (std::uint32_t g = b; g < e;) {
      std::uint32_t h = g + 1;
      while (h < e && entries[h].cell == entries[g].cell &&
             (entries[h].alpha >> m.alpha_shift) == (entries[g].alpha >> m.alpha_shift))
        ++h;
      entries[kept++] = entries[g];
      if (h - g > 1) entries[kept++] = entries[h - 1];
      g = h;
    }
  }
  first[cells] = static_cast<std::uint32_t>(kept);
  entries.resize(kept);
  entries.shrink_to_fit();
}

/// `lines` thinned to one per voxel of `step` (the one nearest the voxel's centre).
PpfLines thinLines(const PpfLines& lines, double step) {
  Cloud cloud;
  NormalCloud directions;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const Eigen::Vector3f p = lines.points[i].cast<float>(), t = lines.directions[i].cast<float>();
    cloud.push_back(Point(p.x(), p.y(), p.z()));
    directions.push_back(pcl::Normal(t.x(), t.y(), t.z()));
  }
  PpfLines out;
  const bool faces = lines.face_a.size() == lines.size() && lines.face_b.size() == lines.size();
  for (const int i : voxelSample(cloud, directions, step)) {
    const auto k = static_cast<std::size_t>(i);
    out.points.push_back(lines.points[k]);
    out.directions.push_back(lines.directions[k]);
    if (faces) {
      out.face_a.push_back(lines.face_a[k]);
      out.face_b.push_back(lines.face_b[k]);
    }
  }
  return out;
}
}  // namespace

PpfLines modelEdges(const Cloud& points, const NormalCloud& normals, double step,
                    double edge_angle_deg) {
  PpfLines lines;
  if (points.size() != normals.size() || points.size() < 2 || !(step > 0)) return lines;
  const PointIndex index(CloudConstPtr(std::shared_ptr<const Cloud>(), &points));
  // The sample's spacing: the median distance to the nearest point (of up to 2000 points).
  std::vector<float> gaps;
  {
    std::size_t nn[2];
    float d2[2];
    for (std::size_t i = 0; i < points.size(); i += std::max<std::size_t>(1, points.size() / 2000))
      if (pcl::isFinite(points[i]) && index.nearestK(points[i].getVector3fMap(), 2, nn, d2) == 2)
        gaps.push_back(std::sqrt(d2[1]));
  }
  if (gaps.empty()) return lines;
  std::nth_element(gaps.begin(), gaps.begin() + static_cast<long>(gaps.size() / 2), gaps.end());
  const double radius = 2.5 * gaps[gaps.size() / 2];
  const double cos_edge = std::cos(edge_angle_deg * kTwoPi / 360.0);
  std::vector<std::pair<std::size_t, float>> near;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = points[i].getVector3fMap().cast<double>();
    const Eigen::Vector3d n = normals[i].getNormalVector3fMap().cast<double>().normalized();
    if (!p.allFinite() || !n.allFinite()) continue;
    index.within(points[i].getVector3fMap(), static_cast<float>(radius * radius), near);
    for (const auto& [j, d2] : near) {
      const Eigen::Vector3d q = points[j].getVector3fMap().cast<double>();
      const Eigen::Vector3d m = normals[j].getNormalVector3fMap().cast<double>().normalized();
      const double c = n.dot(m);
      // Convex: the other face falls away behind this one's plane.
      if (!m.allFinite() || !(c < cos_edge) || (q - p).dot(n) > 0) continue;
      // The point nearest p on both planes: p + a n + b m with n.x = n.p and m.x = m.q.
      const double b = m.dot(q - p) / (1.0 - c * c), a = -b * c;
      lines.points.push_back(p + a * n + b * m);
      lines.directions.push_back(n.cross(m).normalized());
      lines.face_a.push_back(n);
      lines.face_b.push_back(m);
      break;
    }
  }
  return thinLines(lines, step);
}

PpfLines sceneBoundary(const Cloud& region, const Cloud& raw, const Intrinsics& K, double step,
                       double jump_mm) {
  PpfLines out;
  if (!raw.isOrganized() || raw.size() != static_cast<std::size_t>(raw.width) * raw.height ||
      !(step > 0))
    return out;
  const int W = static_cast<int>(raw.width), H = static_cast<int>(raw.height);
  auto silhouette = std::make_shared<Cloud>();
  for (const Point& p : region) {
    if (!pcl::isFinite(p) || !(p.z > 0)) continue;
    const int u = static_cast<int>(std::lround(K.fx * p.x / p.z + K.cx));
    const int v = static_cast<int>(std::lround(K.fy * p.y / p.z + K.cy));
    if (u < 0 || v < 0 || u >= W || v >= H) continue;
    const int s = std::max(1, static_cast<int>(std::lround(1.0 * K.fx / p.z)));  // about 1 mm
    bool behind = false, in_front = false;
    for (int dv = -s; dv <= s; dv += s)
      for (int du = -s; du <= s; du += s) {
        const int a = u + du, b = v + dv;
        if ((du == 0 && dv == 0) || a < 0 || b < 0 || a >= W || b >= H) continue;
        const Point& q = raw.at(a, b);
        if (!pcl::isFinite(q) || q.z > p.z + jump_mm)
          behind = true;
        else if (q.z < p.z - jump_mm)
          in_front = true;
      }
    if (behind && !in_front) silhouette->push_back(p);
  }
  if (silhouette->size() < 3) return out;
  // The outline's direction at each thinned point: the principal axis of the silhouette
  // points within `step`, when it has one (the largest spread at least 4x the next).
  const PointIndex index(silhouette);
  NormalCloud unused;
  unused.resize(silhouette->size());
  for (auto& n : unused) n.normal_x = n.normal_y = n.normal_z = 1.0f;
  std::vector<std::pair<std::size_t, float>> near;
  for (const int i : voxelSample(*silhouette, unused, step)) {
    const Point& c = (*silhouette)[static_cast<std::size_t>(i)];
    index.within(c.getVector3fMap(), static_cast<float>(step * step), near);
    if (near.size() < 5) continue;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& nb : near) mean += (*silhouette)[nb.first].getVector3fMap().cast<double>();
    mean /= static_cast<double>(near.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& nb : near) {
      const Eigen::Vector3d d = (*silhouette)[nb.first].getVector3fMap().cast<double>() - mean;
      cov += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    if (!(eig.eigenvalues()(2) >= 4.0 * eig.eigenvalues()(1))) continue;
    out.points.push_back(c.getVector3fMap().cast<double>());
    out.directions.push_back(eig.eigenvectors().col(2));
  }
  return out;
}

std::shared_ptr<const PpfModel> buildPpfModel(const Cloud& points, const NormalCloud& normals,
                                              double diameter, const PpfConfig& config,
                                              const SymmetryGroup& symmetry) {
  if (points.empty() || normals.size() != points.size() || !(diameter > 0))
    throw std::invalid_argument("PPF model needs points with normals");
  if (config.angle_bins < 4 || config.angle_bins > 360 || !(config.sampling_fraction >= 0.01))
    throw std::invalid_argument("PPF: angle_bins must be 4-360 and sampling_fraction >= 0.01");
  auto m = std::make_shared<PpfModel>();
  m->diameter = diameter;
  m->symmetry = symmetry;
  m->distance_step = config.sampling_fraction * diameter;
  m->angle_bins = config.angle_bins;
  const auto idx = voxelSample(points, normals, m->distance_step);
  m->points = std::make_shared<Cloud>(points, idx);
  m->normals = std::make_shared<NormalCloud>(normals, idx);
  const std::size_t n = m->points->size();
  std::vector<Eigen::Vector3d> P(n), N(n);
  for (std::size_t i = 0; i < n; ++i) {
    P[i] = (*m->points)[i].getVector3fMap().cast<double>();
    N[i] = (*m->normals)[i].getNormalVector3fMap().cast<double>().normalized();
    m->to_local.push_back(toLocal(P[i], N[i]));
  }
  m->distance_cells = static_cast<int>(diameter / m->distance_step) + 2;
  m->angle_cells = config.angle_bins / 2 + 2;
  // A power of two per bin (2^11 for 30 bins: 0.006 deg), so a vote's bin is a shift.
  m->alpha_shift = 0;
  while ((config.angle_bins << (m->alpha_shift + 1)) <= 65535) ++m->alpha_shift;
  m->alpha_steps = config.angle_bins << m->alpha_shift;
  fillTable(
      *m, n, n,
      [&](std::size_t r, std::size_t i) -> std::optional<Eigen::Vector4d> {
        if (i == r) return std::nullopt;
        return feature(P[r], N[r], P[i], N[i]);
      },
      [&](std::size_t r, std::size_t i) { return alphaOf(m->to_local[r], P[i]); }, m->first,
      m->entries, m->pairs);
  if (config.boundary_regions != "none" && config.boundary_weight > 0) {
    m->edges = modelEdges(points, normals, m->distance_step, config.edge_angle_deg);
    fillTable(
        *m, n, m->edges.size(),
        [&](std::size_t r, std::size_t i) -> std::optional<Eigen::Vector4d> {
          return boundaryFeature(P[r], N[r], m->edges.points[i], m->edges.directions[i]);
        },
        [&](std::size_t r, std::size_t i) { return alphaOf(m->to_local[r], m->edges.points[i]); },
        m->edge_first, m->edge_entries, m->edge_pairs);
  }
  return m;
}

std::vector<Hypothesis> matchPpf(const PpfModel& model, const Cloud& scene,
                                 const NormalCloud& normals, const PpfConfig& config,
                                 const PpfLines* boundary) {
  std::vector<Hypothesis> out;
  if (scene.size() != normals.size() || scene.empty() || model.points->empty()) return out;
  const auto idx = voxelSample(scene, normals, model.distance_step);
  const std::size_t n = idx.size();
  if (n < 3) return out;
  std::vector<Eigen::Vector3d> P(n), N(n);
  for (std::size_t i = 0; i < n; ++i) {
    P[i] = scene[static_cast<std::size_t>(idx[i])].getVector3fMap().cast<double>();
    N[i] = normals[static_cast<std::size_t>(idx[i])]
               .getNormalVector3fMap()
               .cast<double>()
               .normalized();
  }
  const int bins = config.angle_bins;
  const double astep = kTwoPi / bins;
  const std::size_t m = model.points->size();
  const std::size_t cells = m * static_cast<std::size_t>(bins);
  const double d2max = model.diameter * model.diameter;
  const int steps = model.alpha_steps, half = steps / 2, bin_shift = model.alpha_shift;
  if (bins != model.angle_bins || steps != bins << bin_shift) return out;  // built for other bins

  struct Vote {
    Eigen::Isometry3d pose;
    int votes;
  };
  // Reference points vote independently (each has its own accumulator), so they run in
  // parallel; their peaks are kept per reference and joined in reference order, which makes the
  // result independent of the schedule.
  const std::size_t stride = static_cast<std::size_t>(std::max(1, config.reference_stride));
  const std::size_t references = (n + stride - 1) / stride;
  std::vector<std::vector<Vote>> peaks_of(references);
  // The most crowded cells hold the pairs of two points on one flat face: each one fits every
  // point of every face at every angle. Leaving them out (ppf.max_cell_pairs) spares most of the
  // voting, and their mass would bury the peaks of the pairs that span two faces, which are the
  // ones that tell the poses apart.
  const std::uint32_t max_cell = config.max_cell_pairs > 0
                                     ? static_cast<std::uint32_t>(config.max_cell_pairs)
                                     : std::numeric_limits<std::uint32_t>::max();
  const bool use_boundary = boundary && config.boundary_weight > 0 && !model.edge_entries.empty();
  const std::size_t nb = use_boundary ? boundary->size() : 0;
  const auto boundary_weight = static_cast<float>(config.boundary_weight);
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, references, 4),
      [&](const tbb::blocked_range<std::size_t>& range) {
        std::vector<float> acc(cells);
        std::vector<std::uint32_t> stamp(cells, 0);  // one vote per scene pair and cell
        std::uint32_t pair_id = 0;
        for (std::size_t ri = range.begin(); ri != range.end(); ++ri) {
          const std::size_t r = ri * stride;
          std::fill(acc.begin(), acc.end(), 0.0f);
          const Eigen::Isometry3d Ts = toLocal(P[r], N[r]);
          // One scene pair's votes: its feature's cells in one table, at its angle alpha_s.
          const auto vote = [&](const Eigen::Vector4d& f, const Eigen::Vector3d& second,
                                const std::vector<std::uint32_t>& firsts,
                                const std::vector<PpfModel::Entry>& entries,
                                const std::vector<std::uint32_t>& pairs, float pair_weight,
                                std::size_t salt) {
            long keys[16];
            const int nk = neighbourCells(model, f, astep, config.spread_angles, keys);
            const int alpha_s = alphaStep(alphaOf(Ts, second), steps);
            ++pair_id;
            for (int k = 0; k < nk; ++k) {
              const auto key = static_cast<std::size_t>(keys[k]);
              const std::uint32_t first = firsts[key], end = firsts[key + 1];
              const std::uint32_t count = pairs[key];
              if (count == 0 || count > max_cell) continue;
              // Cells crowded by flat-face pairs (but not beyond max_cell) say little: their
              // votes are weighted down in inverse proportion to their size.
              const bool crowded = count > static_cast<std::uint32_t>(config.max_bucket);
              float weight = crowded
                                 ? static_cast<float>(config.max_bucket) / static_cast<float>(count)
                                 : 1.0f;
              weight *= pair_weight;
              std::uint32_t begin = first, step = 1;
              if (crowded && config.sample_crowded) {
                // Every step-th stored pair, from an offset that depends on the scene pair only
                // (not on the schedule), each with the weight the whole cell would have had per
                // pair.
                step = (count + static_cast<std::uint32_t>(config.max_bucket) - 1) /
                       static_cast<std::uint32_t>(config.max_bucket);
                begin = first + static_cast<std::uint32_t>(salt % step);
                weight *= static_cast<float>(step);
              }
              // alpha = alpha_s - alpha_m, in fine steps; shifted by half a turn so that bin 0
              // starts at -pi as the peak's angle below expects.
              const int shift = alpha_s + steps + half;
              for (std::uint32_t q = begin; q < end; q += step) {
                const PpfModel::Entry e = entries[q];
                int a = shift - e.alpha;
                if (a >= steps) a -= steps;
                if (a >= steps) a -= steps;
                const std::size_t cell = e.cell + (static_cast<std::uint32_t>(a) >> bin_shift);
                if (stamp[cell] == pair_id) continue;
                stamp[cell] = pair_id;
                acc[cell] += weight;
              }
            }
          };
          for (std::size_t i = 0; i < n; ++i) {
            if (i == r || (P[i] - P[r]).squaredNorm() > d2max) continue;
            vote(feature(P[r], N[r], P[i], N[i]), P[i], model.first, model.entries, model.pairs,
                 1.0f, r * 31 + i);
          }
          // Surface to boundary: the silhouette points against the model's edges.
          for (std::size_t b = 0; b < nb; ++b) {
            const Eigen::Vector3d& q = boundary->points[b];
            if ((q - P[r]).squaredNorm() > d2max) continue;
            vote(boundaryFeature(P[r], N[r], q, boundary->directions[b]), q, model.edge_first,
                 model.edge_entries, model.edge_pairs, boundary_weight, r * 31 + n + b);
          }
          // The strongest peaks of this reference point (Drost: one; more keep the right pose when
          // a mirrored one wins the first place on a flat face).
          float first = 0;
          for (int peak = 0; peak < std::max(1, config.peaks_per_reference); ++peak) {
            const auto best = std::max_element(acc.begin(), acc.end());
            if (*best < 3 || (peak > 0 && *best < config.peak_ratio * first)) break;
            if (peak == 0) first = *best;
            const std::size_t cell = static_cast<std::size_t>(best - acc.begin());
            const std::size_t mr = cell / static_cast<std::size_t>(bins);
            const int ab = static_cast<int>(cell % static_cast<std::size_t>(bins));
            const double alpha = -kTwoPi / 2 + (ab + 0.5) * astep;
            // s_i = Ts^-1 Rx(alpha) Tm m_i  (Drost et al. eq. 2).
            const Eigen::Isometry3d pose = Ts.inverse() *
                                           Eigen::AngleAxisd(alpha, Eigen::Vector3d::UnitX()) *
                                           model.to_local[mr];
            peaks_of[ri].push_back({pose, static_cast<int>(std::lround(*best))});
            for (int d = -1; d <= 1; ++d)  // suppress the peak and its neighbouring angles
              acc[mr * static_cast<std::size_t>(bins) +
                  static_cast<std::size_t>((ab + d + bins) % bins)] = 0;
          }
        }
      });
  std::vector<Vote> votes;
  for (auto& p : peaks_of) votes.insert(votes.end(), p.begin(), p.end());

  // Pose clustering: greedy, best first; a cluster's pose is its best member's.
  std::stable_sort(votes.begin(), votes.end(),
                   [](const Vote& a, const Vote& b) { return a.votes > b.votes; });
  const double tmax = config.cluster_translation_fraction * model.diameter;
  const double rmax = config.cluster_rotation_deg * kTwoPi / 360.0;
  for (const auto& v : votes) {
    bool merged = false;
    for (auto& h : out) {
      // Poses the part's symmetry makes equivalent are one cluster: for a symmetric part the
      // votes spread over its equivalent poses, and separate clusters of them would fill
      // max_hypotheses with one part.
      const auto [dt, dr] = poseError(model.symmetry, h.T_init, v.pose);
      if (dt < tmax && dr < rmax) {
        h.votes += v.votes;
        merged = true;
        break;
      }
    }
    if (!merged) out.push_back({v.pose, v.votes});
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Hypothesis& a, const Hypothesis& b) { return a.votes > b.votes; });
  if (out.size() > static_cast<std::size_t>(std::max(0, config.max_hypotheses)))
    out.resize(static_cast<std::size_t>(std::max(0, config.max_hypotheses)));
  return out;
}

}  // namespace binpick
