// The preview renderer and the only libpng user of the io component.
#include <png.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "solver/io/AtomicFile.h"
#include "solver/io/PreviewImage.h"

namespace nbflip {
namespace {

using Rgb = Eigen::Vector3f;

Rgb toRgb(const std::array<float, 3>& c) {
  return Rgb(c[0], c[1], c[2]);
}

/// A pinhole camera on the domain box from the front-right, above: the three-quarter view that
/// shows depth, the floor and two walls at once.
struct Camera {
  Vec3d eye, forward, right, up;
  double tanHalf = 0.0, aspect = 1.0;
  int width = 0, height = 0;
  /// Lens shift and zoom: image coordinates (-1..1) = (normalised view coordinates - shift) * zoom.
  double shiftX = 0.0, shiftY = 0.0, zoom = 1.0;

  Camera(const GridGeometry& g, int w, int h) : width(w), height(h) {
    const Vec3d centre = g.origin + 0.5 * g.extent();
    const double radius = 0.5 * g.extent().norm();
    const double fov = 35.0 * M_PI / 180.0;
    tanHalf = std::tan(0.5 * fov);
    aspect = static_cast<double>(w) / h;
    const Vec3d back = Vec3d(0.85, 0.65, 1.5).normalized();
    forward = -back;
    right = forward.cross(Vec3d::UnitY()).normalized();
    up = right.cross(forward);
    // The nearest distance at which every box corner c lies within 90% of the half-frame: with
    // c - centre = a right + b up + f forward, that is |a| <= 0.9 tanHalf aspect (D + f), and
    // likewise for b; never inside the box's bounding sphere.
    double distance = 1.05 * radius;
    for (int c = 0; c < 8; ++c) {
      const Vec3d v =
          g.extent().cwiseProduct(Vec3d(c & 1, (c >> 1) & 1, c >> 2) - Vec3d::Constant(0.5));
      const double f = v.dot(forward);
      distance = std::max({distance, std::abs(v.dot(right)) / (0.9 * tanHalf * aspect) - f,
                           std::abs(v.dot(up)) / (0.9 * tanHalf) - f});
    }
    eye = centre + distance * back;
    // Seen from above, the box's projection sits low in the frame; shift and zoom the image
    // window (an off-axis projection: the perspective is unchanged) to centre it at 90% size.
    double x0 = 1e30, x1 = -1e30, y0 = 1e30, y1 = -1e30;
    for (int c = 0; c < 8; ++c) {
      const Vec3d v = g.origin + g.extent().cwiseProduct(Vec3d(c & 1, (c >> 1) & 1, c >> 2)) - eye;
      const double z = v.dot(forward);
      x0 = std::min(x0, v.dot(right) / (z * tanHalf * aspect));
      x1 = std::max(x1, v.dot(right) / (z * tanHalf * aspect));
      y0 = std::min(y0, v.dot(up) / (z * tanHalf));
      y1 = std::max(y1, v.dot(up) / (z * tanHalf));
    }
    shiftX = 0.5 * (x0 + x1);
    shiftY = 0.5 * (y0 + y1);
    zoom = 0.9 / std::max(0.5 * (x1 - x0), 0.5 * (y1 - y0));
  }
  Vec3d ray(double px, double py) const {
    const double x = ((2.0 * px / width - 1.0) / zoom + shiftX) * tanHalf * aspect;
    const double y = ((1.0 - 2.0 * py / height) / zoom + shiftY) * tanHalf;
    return (forward + x * right + y * up).normalized();
  }
  /// Pixel coordinates of a world point; false behind the camera.
  bool project(const Vec3d& p, double& px, double& py) const {
    const Vec3d v = p - eye;
    const double z = v.dot(forward);
    if (z <= 1e-9) return false;
    px = 0.5 * ((v.dot(right) / (z * tanHalf * aspect) - shiftX) * zoom + 1.0) * width;
    py = 0.5 * (1.0 - (v.dot(up) / (z * tanHalf) - shiftY) * zoom) * height;
    return true;
  }
};

/// Slab test against the domain box; `entryAxis` is the axis of the face the ray enters through.
bool intersectBox(const Vec3d& o, const Vec3d& d, const Vec3d& lo, const Vec3d& hi, double& t0,
                  double& t1, int& entryAxis, int& exitAxis) {
  t0 = 0.0;
  t1 = std::numeric_limits<double>::infinity();
  entryAxis = exitAxis = -1;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (o[a] < lo[a] || o[a] > hi[a]) return false;
      continue;
    }
    double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    if (ta > t0) {
      t0 = ta;
      entryAxis = a;
    }
    if (tb < t1) {
      t1 = tb;
      exitAxis = a;
    }
  }
  return t0 < t1;
}

enum class Material { None, Liquid, Solid };

struct Hit {
  Material material = Material::None;
  double t = std::numeric_limits<double>::infinity();
  Vec3d normal = Vec3d::UnitY();
};

class Scene {
 public:
  Scene(const CellField& liquid, const NodeField& solid) : liquid_(liquid), solid_(solid) {
    const GridGeometry& g = liquid.geometry();
    lo_ = g.origin;
    hi_ = g.maxCorner();
    h_ = g.h;
  }
  const Vec3d& lo() const { return lo_; }
  const Vec3d& hi() const { return hi_; }
  double h() const { return h_; }

  double distance(const Vec3d& p) const {
    return std::min<double>(liquid_.interpolate(p), solid_.interpolate(p));
  }

  /// Sphere tracing on the trilinear fields: steps of the distance itself, at least h/2 so the
  /// march cannot stall at the surface, and at most a few cells because the liquid phi is only a
  /// true distance inside its narrow band. A sign change is refined by bisection.
  Hit trace(const Vec3d& o, const Vec3d& d, double t0, double t1, int entryAxis) const {
    const double minStep = 0.5 * h_, maxStep = 4.0 * h_;
    double prev = t0, t = t0;
    for (;;) {
      const double dist = distance(o + t * d);
      if (dist <= 0.0) {
        if (t == t0 && entryAxis >= 0) return cutFace(o + t * d, t, d, entryAxis);
        return refine(o, d, prev, t);
      }
      if (t >= t1) return {};
      prev = t;
      t = std::min(t + std::clamp(dist, minStep, maxStep), t1);
    }
  }

 private:
  /// Liquid (or a solid) touching the box wall the ray enters through: the wall cuts it flat.
  Hit cutFace(const Vec3d& p, double t, const Vec3d& d, int axis) const {
    Hit hit;
    hit.t = t;
    hit.material =
        liquid_.interpolate(p) <= solid_.interpolate(p) ? Material::Liquid : Material::Solid;
    hit.normal = Vec3d::Zero();
    hit.normal[axis] = d[axis] > 0.0 ? -1.0 : 1.0;
    return hit;
  }

  Hit refine(const Vec3d& o, const Vec3d& d, double outside, double inside) const {
    for (int n = 0; n < 8; ++n) {
      const double mid = 0.5 * (outside + inside);
      (distance(o + mid * d) > 0.0 ? outside : inside) = mid;
    }
    Hit hit;
    hit.t = inside;
    const Vec3d p = o + inside * d;
    const bool isLiquid = liquid_.interpolate(p) <= solid_.interpolate(p);
    hit.material = isLiquid ? Material::Liquid : Material::Solid;
    hit.normal = isLiquid ? gradient(liquid_, p) : gradient(solid_, p);
    if (hit.normal.dot(d) > 0.0) hit.normal = -hit.normal;
    return hit;
  }

  Vec3d gradient(const Field3<float>& f, const Vec3d& p) const {
    Vec3d g;
    for (int a = 0; a < 3; ++a) {
      const Vec3d e = 0.5 * h_ * Vec3d::Unit(a);
      g[a] = f.interpolate(p + e) - f.interpolate(p - e);
    }
    const double len = g.norm();
    return len > 0.0 ? Vec3d(g / len) : Vec3d(Vec3d::UnitY());
  }

  const CellField& liquid_;
  const NodeField& solid_;
  Vec3d lo_, hi_;
  double h_ = 1.0;
};

/// Headlight (so nothing facing the camera is black) plus a key light from the upper left for
/// shape; Lambert with a Blinn-Phong highlight.
Rgb shade(const Rgb& base, const Vec3d& n, const Vec3d& d, double specular) {
  const Vec3d key = Vec3d(-0.5, 1.0, 0.35).normalized();
  const double diffuse = 0.15 + 0.40 * std::max(0.0, -n.dot(d)) + 0.55 * std::max(0.0, n.dot(key));
  const Vec3d half = (key - d).normalized();
  const double highlight = specular * std::pow(std::max(0.0, n.dot(half)), 48.0);
  return base * static_cast<float>(diffuse) + Rgb::Constant(static_cast<float>(highlight));
}

Rgb background(double py, int height) {
  const float s = static_cast<float>(py / height);
  return Rgb(0.96f, 0.97f, 0.98f) * (1.0f - s) + Rgb(0.78f, 0.81f, 0.85f) * s;
}

/// The floor (the box's bottom face) with a faint checkerboard, so depth and scale read.
Rgb floorColour(const Vec3d& p, const Scene& scene, const Vec3d& d) {
  const double tile = (scene.hi() - scene.lo()).maxCoeff() / 8.0;
  const long cx = std::lround(std::floor((p.x() - scene.lo().x()) / tile));
  const long cz = std::lround(std::floor((p.z() - scene.lo().z()) / tile));
  const float checker = ((cx + cz) % 2 == 0) ? 1.0f : 0.9f;
  return shade(toRgb(PreviewPalette::kFloor) * checker, Vec3d::UnitY(), d, 0.0);
}

/// Box edges as 1-pixel lines; edges behind a surface are drawn faintly.
void drawBoxEdges(const Camera& cam, const Scene& scene, const std::vector<double>& depth,
                  std::vector<Rgb>& image) {
  const Vec3d lo = scene.lo(), hi = scene.hi();
  auto corner = [&](int c) {
    return Vec3d(c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(), c & 4 ? hi.z() : lo.z());
  };
  const Rgb ink(0.12f, 0.13f, 0.15f);
  for (int a = 0; a < 8; ++a) {
    for (int bit = 1; bit <= 4; bit <<= 1) {
      if (a & bit) continue;  // each edge once, from its lower corner
      const Vec3d p0 = corner(a), p1 = corner(a | bit);
      double x0, y0, x1, y1;
      if (!cam.project(p0, x0, y0) || !cam.project(p1, x1, y1)) continue;
      const int steps =
          2 * static_cast<int>(std::ceil(std::max(std::abs(x1 - x0), std::abs(y1 - y0)))) + 1;
      for (int s = 0; s <= steps; ++s) {
        const double f = static_cast<double>(s) / steps;
        const Vec3d p = p0 + f * (p1 - p0);
        double px, py;
        if (!cam.project(p, px, py)) continue;
        const int x = static_cast<int>(px), y = static_cast<int>(py);
        if (x < 0 || y < 0 || x >= cam.width || y >= cam.height) continue;
        const std::size_t n = static_cast<std::size_t>(y) * cam.width + x;
        const bool hidden = (p - cam.eye).norm() > depth[n] + scene.h();
        const float alpha = hidden ? 0.3f : 0.85f;
        image[n] = image[n] * (1.0f - alpha) + ink * alpha;
      }
    }
  }
}

}  // namespace

PreviewImage renderPreview(const CellField& liquidPhi, const NodeField& solidPhi, int width,
                           int height) {
  if (width < 1 || height < 1 || width > 16384 || height > 16384) {
    throw std::runtime_error("preview: image size " + std::to_string(width) + "x" +
                             std::to_string(height) + " is outside 1..16384");
  }
  const GridGeometry& g = liquidPhi.geometry();
  if (g != solidPhi.geometry() || liquidPhi.location() != Location::CellCenter ||
      solidPhi.location() != Location::Node) {
    throw std::runtime_error(
        "preview: liquid phi (cells) and solid phi (nodes) must be on the same grid");
  }
  const Camera cam(g, width, height);
  const Scene scene(liquidPhi, solidPhi);
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  std::vector<Rgb> image(pixels);
  std::vector<double> depth(pixels, std::numeric_limits<double>::infinity());

  tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y) {
      for (int x = 0; x < width; ++x) {
        const std::size_t n = static_cast<std::size_t>(y) * width + x;
        const Vec3d d = cam.ray(x + 0.5, y + 0.5);
        double t0, t1;
        int entry, exit;
        image[n] = background(y + 0.5, height);
        if (!intersectBox(cam.eye, d, scene.lo(), scene.hi(), t0, t1, entry, exit)) continue;
        const Hit hit = scene.trace(cam.eye, d, t0, t1, entry);
        if (hit.material == Material::Liquid) {
          image[n] = shade(toRgb(PreviewPalette::kLiquid), hit.normal, d, 0.35);
          depth[n] = hit.t;
        } else if (hit.material == Material::Solid) {
          image[n] = shade(toRgb(PreviewPalette::kSolid), hit.normal, d, 0.15);
          depth[n] = hit.t;
        } else if (exit == 1 && d.y() < 0.0) {
          image[n] = floorColour(cam.eye + t1 * d, scene, d);
          depth[n] = t1;
        }
      }
    }
  });
  drawBoxEdges(cam, scene, depth, image);

  PreviewImage out;
  out.width = width;
  out.height = height;
  out.rgb.resize(3 * pixels);
  for (std::size_t n = 0; n < pixels; ++n) {
    for (int c = 0; c < 3; ++c) {
      out.rgb[3 * n + c] =
          static_cast<std::uint8_t>(std::lround(255.0f * std::clamp(image[n][c], 0.0f, 1.0f)));
    }
  }
  return out;
}

std::string encodePng(const PreviewImage& image) {
  if (image.rgb.size() != 3 * static_cast<std::size_t>(image.width) * image.height ||
      image.width < 1 || image.height < 1) {
    throw std::runtime_error("PNG: image buffer does not match its " + std::to_string(image.width) +
                             "x" + std::to_string(image.height) + " size");
  }
  png_image png{};
  png.version = PNG_IMAGE_VERSION;
  png.width = static_cast<png_uint_32>(image.width);
  png.height = static_cast<png_uint_32>(image.height);
  png.format = PNG_FORMAT_RGB;
  auto write = [&](void* memory, png_alloc_size_t& size) {
    if (!png_image_write_to_memory(&png, memory, &size, 0, image.rgb.data(), 0, nullptr)) {
      const std::string message = png.message;
      png_image_free(&png);
      throw std::runtime_error("PNG encoding failed: " + message);
    }
  };
  // First call sizes the buffer, the second fills it (libpng's simplified write API).
  png_alloc_size_t size = 0;
  write(nullptr, size);
  std::string bytes(size, '\0');
  write(bytes.data(), size);
  bytes.resize(size);
  return bytes;
}

std::uint64_t writePreviewPng(const std::filesystem::path& path, const PreviewImage& image) {
  return writeFileAtomically(path, encodePng(image));
}

}  // namespace nbflip
