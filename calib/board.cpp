// Calibration boards: geometry, detection, rendering, and the board pose of one capture.
#include <pcl/PCLPointCloud2.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>

#include "calib/calibration.hpp"
#include "cloud/cloud_io.hpp"
#include "core/config_io.hpp"

namespace binpick {

namespace {

struct DictionaryName {
  const char* name;
  int id;
};
constexpr DictionaryName kDictionaries[] = {
    {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
    {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
    {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
    {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
    {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
    {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
    {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
    {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
    {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
    {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
    {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
    {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
    {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
    {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
    {"DICT_7X7_250", cv::aruco::DICT_7X7_250},
    {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
    {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL}};

int dictionaryId(const std::string& name) {
  for (const auto& d : kDictionaries)
    if (name == d.name) return d.id;
  throw std::invalid_argument("board.dictionary: unknown ArUco dictionary '" + name +
                              "' (e.g. DICT_5X5_100)");
}

cv::Ptr<cv::aruco::CharucoBoard> charucoBoard(const BoardConfig& b) {
  return cv::aruco::CharucoBoard::create(
      b.squares_x, b.squares_y, static_cast<float>(b.square_mm), static_cast<float>(b.marker_mm),
      cv::aruco::getPredefinedDictionary(dictionaryId(b.dictionary)));
}

bool isCharuco(const BoardConfig& b) { return b.type == "charuco"; }

/// Centre of OpenCV's ChArUco chessboard corners (their frame starts at a board corner).
Eigen::Vector3d charucoCentre(const BoardConfig& b) {
  return Eigen::Vector3d(b.squares_x * b.square_mm / 2.0, b.squares_y * b.square_mm / 2.0, 0);
}

// Grey value of a texture at a sub-pixel position, bilinear; `outside` beyond the image.
double sampleBilinear(const cv::Mat& img, double u, double v, double outside) {
  const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
  if (u0 < 0 || v0 < 0 || u0 + 1 >= img.cols || v0 + 1 >= img.rows) return outside;
  const double a = u - u0, b = v - v0;
  const auto at = [&](int x, int y) { return static_cast<double>(img.at<std::uint8_t>(y, x)); };
  return (1 - a) * (1 - b) * at(u0, v0) + a * (1 - b) * at(u0 + 1, v0) +
         (1 - a) * b * at(u0, v0 + 1) + a * b * at(u0 + 1, v0 + 1);
}

/// Puts a checkerboard's detected corners into the board's id order: rows along x, the first
/// corner next to the black top-left square. OpenCV may start at any extreme corner and run
/// either way; a front view keeps the printed handedness, and the two diagonal corner squares
/// have different colours when squares_x + squares_y is odd.
void orderCheckerboard(std::vector<cv::Point2f>& c, int nx, int ny, const cv::Mat& gray) {
  auto at = [&](int col, int row) -> cv::Point2f& {
    return c[static_cast<std::size_t>(row * nx + col)];
  };
  // Handedness: x step cross y step must be positive in image coordinates (v down) as in print.
  const cv::Point2f ex = at(nx - 1, 0) - at(0, 0), ey = at(0, ny - 1) - at(0, 0);
  if (ex.x * ey.y - ex.y * ey.x < 0) {
    for (int r = 0; r < ny; ++r) std::reverse(c.begin() + r * nx, c.begin() + (r + 1) * nx);
  }
  // Colour: the square diagonal to corner 0 is black, the one diagonal to the last is white.
  std::vector<cv::Point2f> grid;
  for (int r = 0; r < ny; ++r)
    for (int col = 0; col < nx; ++col)
      grid.emplace_back(static_cast<float>(col), static_cast<float>(r));
  const cv::Mat H = cv::findHomography(grid, c);
  if (H.empty()) return;
  std::vector<cv::Point2f> probe{{-0.5f, -0.5f}, {nx - 0.5f, ny - 0.5f}}, img;
  cv::perspectiveTransform(probe, img, H);
  const double first = sampleBilinear(gray, img[0].x, img[0].y, 128);
  const double last = sampleBilinear(gray, img[1].x, img[1].y, 128);
  if (first > last) std::reverse(c.begin(), c.end());
}

}  // namespace

void check(const BoardConfig& b) {
  if (b.type == "checkerboard") {
    if ((b.squares_x + b.squares_y) % 2 == 0)
      throw KeyError("squares_x", "a checkerboard of " + std::to_string(b.squares_x) + "x" +
                                      std::to_string(b.squares_y) +
                                      " squares looks the same turned by 180 degrees (corner order "
                                      "ambiguous); use one odd and one even count, e.g. 9x6");
    if (b.squares_x == b.squares_y)
      throw KeyError("squares_x", "a square checkerboard has an ambiguous corner order");
  } else {
    dictionaryId(b.dictionary);  // the describe() list and kDictionaries agree
    if (!(b.marker_mm < b.square_mm))
      throw KeyError("marker_mm", "must be smaller than square_mm (" + configNumber(b.square_mm) +
                                      "), got " + configNumber(b.marker_mm));
  }
}

void validate(const BoardConfig& b) {
  try {
    checkConfig(b, "board");
  } catch (const ConfigError& e) {
    throw std::invalid_argument(e.what());
  }
}

std::vector<Eigen::Vector3d> boardCorners(const BoardConfig& b) {
  std::vector<Eigen::Vector3d> out;
  const int nx = b.squares_x - 1, ny = b.squares_y - 1;
  if (isCharuco(b)) {
    const Eigen::Vector3d c = charucoCentre(b);
    const auto board = charucoBoard(b);  // keep the board alive while reading its corners
    for (const auto& p : board->chessboardCorners)
      out.push_back(Eigen::Vector3d(p.x, p.y, p.z) - c);
    return out;
  }
  for (int r = 0; r < ny; ++r)
    for (int col = 0; col < nx; ++col)
      out.emplace_back((col - (nx - 1) / 2.0) * b.square_mm, (r - (ny - 1) / 2.0) * b.square_mm, 0);
  return out;
}

BoardDetection detectBoard(const cv::Mat& gray_in, const BoardConfig& b) {
  BoardDetection det;
  if (gray_in.empty()) {
    det.reason = "empty image";
    return det;
  }
  cv::Mat gray;
  if (gray_in.channels() == 3)
    cv::cvtColor(gray_in, gray, cv::COLOR_BGR2GRAY);
  else
    gray = gray_in;
  if (gray.depth() != CV_8U) gray.convertTo(gray, CV_8U);

  if (isCharuco(b)) {
    const auto board = charucoBoard(b);
    std::vector<std::vector<cv::Point2f>> marker_corners;
    std::vector<int> marker_ids;
    auto params = cv::aruco::DetectorParameters::create();
    params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
    cv::aruco::detectMarkers(gray, board->dictionary, marker_corners, marker_ids, params);
    if (marker_ids.empty()) {
      det.reason = "no ArUco marker of " + b.dictionary + " found";
      return det;
    }
    std::vector<cv::Point2f> corners;
    std::vector<int> ids;
    cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, board, corners, ids);
    if (ids.empty()) {
      det.reason = std::to_string(marker_ids.size()) + " markers but no ChArUco corner";
      return det;
    }
    // The interpolation's own refinement uses a fixed small window; refine once more on the
    // saddle points themselves.
    cv::cornerSubPix(gray, corners, cv::Size(4, 4), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 1e-4));
    for (std::size_t i = 0; i < ids.size(); ++i) {
      det.ids.push_back(ids[i]);
      det.pixels.emplace_back(corners[i].x, corners[i].y);
    }
    return det;
  }

  const int nx = b.squares_x - 1, ny = b.squares_y - 1;
  std::vector<cv::Point2f> corners;
  bool ok = cv::findChessboardCornersSB(
      gray, cv::Size(nx, ny), corners,
      cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY);
  if (!ok) {
    ok = cv::findChessboardCorners(gray, cv::Size(nx, ny), corners,
                                   cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
    if (ok)
      cv::cornerSubPix(gray, corners, cv::Size(5, 5), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 1e-3));
  }
  if (!ok || corners.size() != static_cast<std::size_t>(nx * ny)) {
    det.reason = "no " + std::to_string(nx) + "x" + std::to_string(ny) +
                 " inner-corner checkerboard found (board " + std::to_string(b.squares_x) + "x" +
                 std::to_string(b.squares_y) + " squares)";
    return det;
  }
  orderCheckerboard(corners, nx, ny, gray);
  for (std::size_t i = 0; i < corners.size(); ++i) {
    det.ids.push_back(static_cast<int>(i));
    det.pixels.emplace_back(corners[i].x, corners[i].y);
  }
  return det;
}

BoardTexture boardTexture(const BoardConfig& b, double ppm) {
  validate(b);
  BoardTexture t;
  const double w = b.squares_x * b.square_mm, h = b.squares_y * b.square_mm;
  const int W = static_cast<int>(std::lround((w + 2 * b.margin_mm) * ppm));
  const int H = static_cast<int>(std::lround((h + 2 * b.margin_mm) * ppm));
  if (isCharuco(b)) {
    // Let OpenCV draw its board, then find where its corners landed: the map from board mm to
    // texture pixels follows whatever axis convention this OpenCV version draws with.
    const auto board = charucoBoard(b);
    board->draw(cv::Size(W, H), t.image, static_cast<int>(std::lround(b.margin_mm * ppm)), 1);
    const BoardDetection d = detectBoard(t.image, b);
    const auto model = boardCorners(b);
    if (d.ids.size() < 6)
      throw std::runtime_error("charuco texture: board not detected in its own drawing");
    Eigen::MatrixXd A(d.ids.size(), 3);
    Eigen::MatrixXd B(d.ids.size(), 2);
    for (std::size_t i = 0; i < d.ids.size(); ++i) {
      const auto& m = model[static_cast<std::size_t>(d.ids[i])];
      A.row(static_cast<Eigen::Index>(i)) << m.x(), m.y(), 1.0;
      B.row(static_cast<Eigen::Index>(i)) = d.pixels[i].transpose();
    }
    t.board_to_px = A.colPivHouseholderQr().solve(B).transpose();
  } else {
    t.image = cv::Mat(H, W, CV_8U, cv::Scalar(235));
    t.board_to_px << ppm, 0, ppm * (w / 2 + b.margin_mm) - 0.5, 0, ppm,
        ppm * (h / 2 + b.margin_mm) - 0.5;
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const double x = (u + 0.5) / ppm - b.margin_mm, y = (v + 0.5) / ppm - b.margin_mm;
        const int i = static_cast<int>(std::floor(x / b.square_mm));
        const int j = static_cast<int>(std::floor(y / b.square_mm));
        if (x >= 0 && y >= 0 && i < b.squares_x && j < b.squares_y && (i + j) % 2 == 0)
          t.image.at<std::uint8_t>(v, u) = 20;
      }
  }
  // The physical board: the texture's rectangle mapped back to the board frame.
  const Eigen::Matrix2d L = t.board_to_px.leftCols<2>();
  const Eigen::Vector2d o = t.board_to_px.col(2);
  for (const auto& px : {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(W - 0.5, -0.5),
                         Eigen::Vector2d(-0.5, H - 0.5), Eigen::Vector2d(W - 0.5, H - 0.5)})
    t.extent.extend(Eigen::Vector2d(L.inverse() * (px - o)));
  return t;
}

Capture renderBoardCapture(const BoardTexture& tex, const Intrinsics& K,
                           const Eigen::Isometry3d& T_cam_board, double noise_mm,
                           std::uint64_t seed, const std::string& name) {
  Capture c;
  c.name = name;
  c.gray = cv::Mat(K.height, K.width, CV_8U);
  c.cloud.reset(
      new Cloud(static_cast<std::uint32_t>(K.width), static_cast<std::uint32_t>(K.height)));
  c.cloud->is_dense = true;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> depth_noise(0.0, noise_mm), grey_noise(0.0, 1.5);
  const Eigen::Vector3d n = T_cam_board.linear().col(2);
  const Eigen::Vector3d p0 = T_cam_board.translation();
  const Eigen::Isometry3d T_board_cam = T_cam_board.inverse();
  constexpr double kFloorMm = 1000.0, kFloorGrey = 90.0;
  // Returns the board-frame hit of the ray through (u, v), if it lands on the board.
  auto hit = [&](double u, double v, Eigen::Vector3d* p_cam) -> std::optional<Eigen::Vector2d> {
    const Eigen::Vector3d d((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
    const double den = n.dot(d);
    if (std::abs(den) < 1e-12) return std::nullopt;
    const double lambda = n.dot(p0) / den;
    if (lambda <= 0) return std::nullopt;
    const Eigen::Vector3d p = lambda * d;
    const Eigen::Vector3d b = T_board_cam * p;
    if (!tex.extent.contains(b.head<2>())) return std::nullopt;
    if (p_cam) *p_cam = p;
    return b.head<2>();
  };
  const auto& A = tex.board_to_px;
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      double sum = 0;
      for (double du : {-0.25, 0.25})
        for (double dv : {-0.25, 0.25}) {
          const auto b = hit(u + du, v + dv, nullptr);
          if (!b) {
            sum += kFloorGrey;
            continue;
          }
          const Eigen::Vector2d t = A.leftCols<2>() * *b + A.col(2);
          sum += sampleBilinear(tex.image, t.x(), t.y(), 235);
        }
      c.gray.at<std::uint8_t>(v, u) = cv::saturate_cast<std::uint8_t>(sum / 4.0 + grey_noise(rng));
      Eigen::Vector3d p;
      if (!hit(u, v, &p)) p = Eigen::Vector3d((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0) * kFloorMm;
      p += p.normalized() * depth_noise(rng);
      auto& q = c.cloud->at(static_cast<std::size_t>(u), static_cast<std::size_t>(v));
      q.x = static_cast<float>(p.x());
      q.y = static_cast<float>(p.y());
      q.z = static_cast<float>(p.z());
    }
  return c;
}

Capture loadCapture(const std::filesystem::path& path, double cloud_scale) {
  const std::string name = path.string();
  if (!std::filesystem::exists(path)) throw std::runtime_error(name + ": no such file");
  Capture c;
  c.name = path.filename().string();
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char ch) { return std::tolower(ch); });
  if (ext != ".pcd") {
    c.gray = cv::imread(name, cv::IMREAD_GRAYSCALE);
    if (c.gray.empty()) throw std::runtime_error(name + ": cannot read the image");
    return c;
  }
  pcl::PCLPointCloud2 blob;
  checkHeaderCounts(path);  // before PCL allocates what the header says; names the file
  int rc = -1;
  try {
    rc = pcl::io::loadPCDFile(name, blob);
  } catch (const std::bad_alloc&) {
    throw std::runtime_error(name + ": not enough memory for the points its header gives");
  } catch (const std::length_error& e) {
    throw std::runtime_error(name + ": the header's counts are beyond what can be held (" +
                             e.what() + ")");
  }
  if (rc < 0 || blob.width * blob.height == 0)
    throw std::runtime_error(name + ": cannot read the PCD file (missing, truncated or empty)");
  if (blob.height <= 1)
    throw std::runtime_error(
        name + ": the cloud is not organized (" + std::to_string(blob.width) +
        " x 1): corners cannot be looked up; save the camera's organized cloud");
  bool has_rgb = false, has_intensity = false;
  for (const auto& f : blob.fields) {
    has_rgb |= f.name == "rgb" || f.name == "rgba";
    has_intensity |= f.name == "intensity";
  }
  if (!has_rgb && !has_intensity)
    throw std::runtime_error(
        name + ": the cloud has no rgb or intensity field: the board cannot be found");
  const int W = static_cast<int>(blob.width), H = static_cast<int>(blob.height);
  c.gray = cv::Mat(H, W, CV_8U, cv::Scalar(0));
  c.cloud.reset(new Cloud(blob.width, blob.height));
  c.cloud->is_dense = false;
  const auto copyXyz = [&](const auto& src) {
    for (std::size_t i = 0; i < src.size(); ++i) {
      auto& q = (*c.cloud)[i];
      q.x = static_cast<float>(src[i].x * cloud_scale);
      q.y = static_cast<float>(src[i].y * cloud_scale);
      q.z = static_cast<float>(src[i].z * cloud_scale);
    }
  };
  if (has_rgb) {
    pcl::PointCloud<pcl::PointXYZRGB> rgb;
    pcl::fromPCLPointCloud2(blob, rgb);
    copyXyz(rgb);
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const auto& p = rgb.at(static_cast<std::size_t>(u), static_cast<std::size_t>(v));
        c.gray.at<std::uint8_t>(v, u) =
            cv::saturate_cast<std::uint8_t>(0.299 * p.r + 0.587 * p.g + 0.114 * p.b);
      }
  } else {
    pcl::PointCloud<pcl::PointXYZI> xyzi;
    pcl::fromPCLPointCloud2(blob, xyzi);
    copyXyz(xyzi);
    std::vector<float> vals;
    for (const auto& p : xyzi)
      if (std::isfinite(p.intensity)) vals.push_back(p.intensity);
    if (vals.empty()) throw std::runtime_error(name + ": every intensity is NaN");
    std::sort(vals.begin(), vals.end());
    const float lo = vals[vals.size() / 100], hi = vals[vals.size() - 1 - vals.size() / 100];
    const float span = hi > lo ? hi - lo : 1.0f;
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const float i = xyzi.at(static_cast<std::size_t>(u), static_cast<std::size_t>(v)).intensity;
        c.gray.at<std::uint8_t>(v, u) =
            std::isfinite(i) ? cv::saturate_cast<std::uint8_t>(255.0f * (i - lo) / span) : 0;
      }
  }
  return c;
}

namespace {

/// A corner's 3D position from an organized cloud: the bilinear point of its four neighbours
/// (nearest finite neighbour when one is missing), then the ray through it intersected with a
/// plane fitted to the (2r+1)^2 neighbourhood, which averages the camera's depth noise.
std::optional<Eigen::Vector3d> liftCorner(const Cloud& c, const Eigen::Vector2d& px, int r) {
  const int W = static_cast<int>(c.width), H = static_cast<int>(c.height);
  const auto at = [&](int u, int v) -> std::optional<Eigen::Vector3d> {
    if (u < 0 || v < 0 || u >= W || v >= H) return std::nullopt;
    const auto& p = c.at(static_cast<std::size_t>(u), static_cast<std::size_t>(v));
    if (!pcl::isFinite(p)) return std::nullopt;
    return Eigen::Vector3d(p.x, p.y, p.z);
  };
  const int u0 = static_cast<int>(std::floor(px.x())), v0 = static_cast<int>(std::floor(px.y()));
  const double a = px.x() - u0, b = px.y() - v0;
  std::optional<Eigen::Vector3d> p;
  const auto p00 = at(u0, v0), p10 = at(u0 + 1, v0), p01 = at(u0, v0 + 1), p11 = at(u0 + 1, v0 + 1);
  if (p00 && p10 && p01 && p11) {
    p = (1 - a) * (1 - b) * *p00 + a * (1 - b) * *p10 + (1 - a) * b * *p01 + a * b * *p11;
  } else {
    double best = 1e9;
    for (int dv = -r; dv <= r; ++dv)
      for (int du = -r; du <= r; ++du)
        if (const auto q = at(u0 + du, v0 + dv)) {
          const double d2 = std::pow(u0 + du - px.x(), 2) + std::pow(v0 + dv - px.y(), 2);
          if (d2 < best) best = d2, p = q;
        }
  }
  if (!p) return std::nullopt;
  if (r <= 0) return p;
  std::vector<Eigen::Vector3d> nb;
  const int uc = static_cast<int>(std::lround(px.x())), vc = static_cast<int>(std::lround(px.y()));
  for (int dv = -r; dv <= r; ++dv)
    for (int du = -r; du <= r; ++du)
      if (const auto q = at(uc + du, vc + dv)) nb.push_back(*q);
  if (nb.size() < 6) return p;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& q : nb) mean += q;
  mean /= static_cast<double>(nb.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& q : nb) cov += (q - mean) * (q - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  const Eigen::Vector3d n = es.eigenvectors().col(0);
  // Not a plane (an edge of the board, a step to the background): keep the bilinear point.
  const double thickness = std::sqrt(std::max(0.0, es.eigenvalues()(0)) / nb.size());
  const double extent = std::sqrt(std::max(0.0, es.eigenvalues()(1)) / nb.size());
  if (thickness > 0.2 * extent) return p;
  const double den = n.dot(*p);
  if (std::abs(den) < 1e-9) return p;
  const double lambda = n.dot(mean) / den;
  if (!(lambda > 0.95 && lambda < 1.05)) return p;
  return Eigen::Vector3d(lambda * *p);
}

}  // namespace

Eigen::Isometry3d fitBoardPose(const std::vector<Eigen::Vector3d>& board_pts,
                               const std::vector<Eigen::Vector3d>& cam_pts, const std::string& name,
                               double* rms, bool check_facing) {
  const std::size_t n = board_pts.size();
  if (n < 3 || cam_pts.size() != n)
    throw std::runtime_error(name + ": " + std::to_string(n) +
                             " corners: a board pose needs at least 3");
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (std::size_t i = 0; i < n; ++i) {
    src.col(static_cast<Eigen::Index>(i)) = board_pts[i];
    dst.col(static_cast<Eigen::Index>(i)) = cam_pts[i];
  }
  const Eigen::Vector3d mean = src.rowwise().mean();
  Eigen::JacobiSVD<Eigen::Matrix3Xd> svd(src.colwise() - mean, Eigen::ComputeThinU);
  if (svd.singularValues()(1) < 1e-6 * std::max(1.0, svd.singularValues()(0)))
    throw std::runtime_error(name + ": the detected corners are collinear: no board pose");
  // Umeyama 1991 without scale; Eigen corrects a reflection (det -1) to the nearest rotation.
  Eigen::Isometry3d T(Eigen::umeyama(src, dst, false));
  if (!T.matrix().allFinite()) throw std::runtime_error(name + ": board fit failed (non-finite)");
  // A planar board fits with its mirror image turned over: the fit must show the printed face,
  // whose z axis points away from the camera (board frame: z = x cross y, into the board).
  if (check_facing && T.linear().col(2).dot(T.translation()) <= 0)
    throw std::runtime_error(name +
                             ": the board fit shows the back of the board (mirrored corner "
                             "order, or the cloud is not in the camera frame)");
  if (rms) {
    double s = 0;
    for (std::size_t i = 0; i < n; ++i) s += (T * board_pts[i] - cam_pts[i]).squaredNorm();
    *rms = std::sqrt(s / static_cast<double>(n));
  }
  return T;
}

std::optional<Observation> observe(const Capture& cap, const Eigen::Isometry3d& T_rob_flange,
                                   const std::string& name, const HandEyeConfig& cfg,
                                   const std::optional<CameraModel>& camera, std::string* reason) {
  auto fail = [&](const std::string& why) -> std::optional<Observation> {
    if (reason) *reason = why;
    return std::nullopt;
  };
  const BoardDetection det = detectBoard(cap.gray, cfg.board);
  if (!det.found()) return fail("board not found in " + cap.name + ": " + det.reason);
  if (static_cast<int>(det.ids.size()) < cfg.min_corners)
    return fail("only " + std::to_string(det.ids.size()) + " board corners found in " + cap.name +
                " (min_corners " + std::to_string(cfg.min_corners) + ")");
  const auto model = boardCorners(cfg.board);
  Observation o;
  o.name = name;
  o.T_rob_flange = T_rob_flange;
  const bool use_cloud = cfg.board_pose == "cloud" || (cfg.board_pose == "auto" && cap.cloud);
  if (use_cloud && !cap.cloud)
    return fail(cap.name + " is an image: board_pose 'cloud' needs an organized cloud capture");
  if (!use_cloud && !camera)
    return fail(cap.name + ": PnP needs the camera intrinsics (intrinsics: in the dataset file)");

  // Undistorted pixels for the reprojection residual (a Zivid cloud is already undistorted).
  std::vector<Eigen::Vector2d> pixels = det.pixels;
  if (camera && !camera->distortion.empty()) {
    std::vector<cv::Point2f> in, out;
    for (const auto& p : det.pixels)
      in.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    const cv::Matx33d Km(camera->K.fx, 0, camera->K.cx, 0, camera->K.fy, camera->K.cy, 0, 0, 1);
    cv::undistortPoints(in, out, Km, camera->distortion, cv::noArray(), Km);
    for (std::size_t i = 0; i < out.size(); ++i) pixels[i] = Eigen::Vector2d(out[i].x, out[i].y);
  }

  if (use_cloud) {
    std::vector<Eigen::Vector3d> bp, cp;
    std::vector<Eigen::Vector2d> px;
    for (std::size_t i = 0; i < det.ids.size(); ++i)
      if (const auto p = liftCorner(*cap.cloud, det.pixels[i], cfg.lift_window)) {
        o.ids.push_back(det.ids[i]);
        bp.push_back(model[static_cast<std::size_t>(det.ids[i])]);
        cp.push_back(*p);
        px.push_back(pixels[i]);
      }
    if (static_cast<int>(cp.size()) < cfg.min_corners)
      return fail(cap.name + ": only " + std::to_string(cp.size()) +
                  " corners have a 3D point in the cloud (holes under the board?)");
    std::vector<double> z;
    for (const auto& p : cp) z.push_back(p.z());
    std::nth_element(z.begin(), z.begin() + static_cast<long>(z.size() / 2), z.end());
    if (z[z.size() / 2] < 20.0)
      return fail(cap.name + ": the board is " + std::to_string(z[z.size() / 2]) +
                  " from the camera: the cloud looks like metres (give cloud_units: m)");
    try {
      o.T_cam_board = fitBoardPose(bp, cp, cap.name, &o.fit_rms, !isCharuco(cfg.board));
      // Corners whose lookup hit a hole edge or the background: drop them and fit again.
      const double gate = std::max(1.0, 4.0 * o.fit_rms);
      std::vector<Eigen::Vector3d> bp2, cp2;
      std::vector<Eigen::Vector2d> px2;
      std::vector<int> ids2;
      for (std::size_t i = 0; i < cp.size(); ++i)
        if ((o.T_cam_board * bp[i] - cp[i]).norm() <= gate) {
          bp2.push_back(bp[i]), cp2.push_back(cp[i]), px2.push_back(px[i]),
              ids2.push_back(o.ids[i]);
        }
      if (static_cast<int>(cp2.size()) >= cfg.min_corners && cp2.size() < cp.size()) {
        o.T_cam_board = fitBoardPose(bp2, cp2, cap.name, &o.fit_rms, !isCharuco(cfg.board));
        cp = cp2, px = px2, o.ids = ids2;
      }
    } catch (const std::exception& e) {
      return fail(e.what());
    }
    o.points = cp;
    o.pixels = px;
    return o;
  }

  // PnP with the intrinsics: IPPE for a plane (Collins & Bartoli 2014), then LM.
  std::vector<cv::Point3f> obj;
  std::vector<cv::Point2f> img;
  for (std::size_t i = 0; i < det.ids.size(); ++i) {
    const auto& m = model[static_cast<std::size_t>(det.ids[i])];
    obj.emplace_back(static_cast<float>(m.x()), static_cast<float>(m.y()), 0.f);
    img.emplace_back(static_cast<float>(pixels[i].x()), static_cast<float>(pixels[i].y()));
  }
  const cv::Matx33d Km(camera->K.fx, 0, camera->K.cx, 0, camera->K.fy, camera->K.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  if (!cv::solvePnP(obj, img, Km, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE))
    return fail(cap.name + ": PnP failed");
  cv::solvePnPRefineLM(obj, img, Km, cv::noArray(), rvec, tvec);
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) o.T_cam_board.linear()(r, c) = R.at<double>(r, c);
    o.T_cam_board.translation()(r) = tvec.at<double>(r);
  }
  std::vector<cv::Point2f> proj;
  cv::projectPoints(obj, rvec, tvec, Km, cv::noArray(), proj);
  double s = 0;
  for (std::size_t i = 0; i < proj.size(); ++i) s += std::pow(cv::norm(proj[i] - img[i]), 2);
  o.fit_rms = std::sqrt(s / static_cast<double>(proj.size()));
  if (o.fit_rms > 5.0)
    return fail(cap.name + ": board PnP reprojects " + std::to_string(o.fit_rms) +
                " px off: wrong board size or corner order");
  if (o.T_cam_board.translation().z() < 20.0)
    return fail(cap.name + ": the board is " + std::to_string(o.T_cam_board.translation().z()) +
                " from the camera: square_mm or the intrinsics are in the wrong unit");
  o.ids = det.ids;
  o.pixels = pixels;
  return o;
}

Intrinsics intrinsicsFromCloud(const Cloud& c) {
  if (c.height <= 1) throw std::runtime_error("intrinsics: the cloud is not organized");
  // u = fx * x/z + cx and v = fy * y/z + cy, linear in (fx, cx) and (fy, cy).
  Eigen::Matrix2d Au = Eigen::Matrix2d::Zero(), Av = Eigen::Matrix2d::Zero();
  Eigen::Vector2d bu = Eigen::Vector2d::Zero(), bv = Eigen::Vector2d::Zero();
  std::size_t n = 0;
  const std::size_t step = std::max<std::size_t>(1, c.size() / 20000);
  for (std::size_t i = 0; i < c.size(); i += step) {
    const auto& p = c[i];
    if (!pcl::isFinite(p) || p.z <= 0) continue;
    const double u = static_cast<double>(i % c.width), v = static_cast<double>(i / c.width);
    const Eigen::Vector2d a(p.x / p.z, 1.0), b(p.y / p.z, 1.0);
    Au += a * a.transpose(), bu += a * u;
    Av += b * b.transpose(), bv += b * v;
    ++n;
  }
  if (n < 100) throw std::runtime_error("intrinsics: fewer than 100 finite points in the cloud");
  const Eigen::Vector2d su = Au.ldlt().solve(bu), sv = Av.ldlt().solve(bv);
  Intrinsics K;
  K.fx = su(0), K.cx = su(1), K.fy = sv(0), K.cy = sv(1);
  K.width = static_cast<int>(c.width), K.height = static_cast<int>(c.height);
  return K;
}

}  // namespace binpick
