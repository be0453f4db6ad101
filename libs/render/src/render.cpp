#include "twosq/render/render.hpp"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "twosq/error.hpp"

namespace twosq::render {

Camera Camera::look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, double fov_degrees) {
  Camera c;
  c.eye = eye;
  c.forward = (target - eye).normalized();
  Eigen::Vector3d up(0, 1, 0);
  if (std::abs(c.forward.dot(up)) > 1 - 1e-9) up = Eigen::Vector3d(0, 0, 1);
  c.right = c.forward.cross(up).normalized();
  c.down = c.forward.cross(c.right).normalized();  // right × down = forward: a right-handed image frame
  c.tan_half_fov = std::tan(0.5 * fov_degrees * std::numbers::pi / 180.0);
  return c;
}

Eigen::Vector3d Camera::ray(int x, int y, int size) const {
  const double nx = (2.0 * (x + 0.5) / size - 1.0) * tan_half_fov;
  const double ny = (2.0 * (y + 0.5) / size - 1.0) * tan_half_fov;
  return (forward + nx * right + ny * down).normalized();
}

std::vector<Camera> view_grid(int elevations, int azimuths, const Eigen::Vector3d& target, double distance,
                              double fov_degrees) {
  std::vector<Camera> cameras;
  const double deg = std::numbers::pi / 180.0;
  for (int i = 0; i < elevations; ++i)
    for (int j = 0; j < azimuths; ++j) {
      const double e = 360.0 * i / elevations * deg, a = 360.0 * j / azimuths * deg;
      const Eigen::Vector3d dir(std::cos(e) * std::sin(a), std::sin(e), std::cos(e) * std::cos(a));
      cameras.push_back(Camera::look_at(target + distance * dir, target, fov_degrees));
    }
  return cameras;
}

Index View::foreground() const {
  return Index(std::count_if(triangle.begin(), triangle.end(), [](int t) { return t >= 0; }));
}

struct Renderer::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  Mesh mesh;
  Points normals;
  int threads = 1;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

namespace {
std::string embree_error(RTCDevice device) {
  switch (rtcGetDeviceError(device)) {
    case RTC_ERROR_OUT_OF_MEMORY:
      return "out of memory";
    case RTC_ERROR_INVALID_ARGUMENT:
      return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION:
      return "invalid operation";
    case RTC_ERROR_UNSUPPORTED_CPU:
      return "unsupported CPU";
    default:
      return "unknown error";
  }
}
}  // namespace

Renderer::Renderer(const Mesh& mesh, const Points& vertex_normals, int threads) : impl_(std::make_unique<Impl>()) {
  Impl& r = *impl_;
  r.mesh = mesh;
  r.normals = vertex_normals;
  r.threads = std::max(1, threads);
  const std::string config = "threads=" + std::to_string(r.threads);
  r.device = rtcNewDevice(config.c_str());
  if (!r.device) throw RunError("Embree: cannot create a device: " + embree_error(nullptr));
  r.scene = rtcNewScene(r.device);
  rtcSetSceneBuildQuality(r.scene, RTC_BUILD_QUALITY_HIGH);
  RTCGeometry geometry = rtcNewGeometry(r.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                        3 * sizeof(float), std::size_t(mesh.num_vertices())));
  auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                           3 * sizeof(unsigned), std::size_t(mesh.num_triangles())));
  if (!v || !t) {
    rtcReleaseGeometry(geometry);
    throw RunError("Embree: cannot allocate the mesh buffers: " + embree_error(r.device));
  }
  for (Index i = 0; i < mesh.num_vertices(); ++i)
    for (int k = 0; k < 3; ++k) v[3 * i + k] = float(mesh.vertices(i, k));
  for (Index f = 0; f < mesh.num_triangles(); ++f)
    for (int k = 0; k < 3; ++k) t[3 * f + k] = unsigned(mesh.triangles(f, k));
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(r.scene, geometry);
  rtcReleaseGeometry(geometry);
  rtcCommitScene(r.scene);
  if (rtcGetDeviceError(r.device) != RTC_ERROR_NONE)
    throw RunError("Embree: cannot build the scene: " + embree_error(r.device));
}

Renderer::~Renderer() = default;

View Renderer::render(const Camera& camera, int size) const {
  const Impl& r = *impl_;
  View view;
  view.size = size;
  const std::size_t n = std::size_t(size) * std::size_t(size);
  view.triangle.assign(n, -1);
  view.u.assign(n, 0.f), view.v.assign(n, 0.f), view.depth.assign(n, 0.f), view.grey.assign(n, 0.f);
  view.normal.assign(n, Eigen::Vector3f::Zero());
  view.point.assign(n, Eigen::Vector3f::Zero());
#pragma omp parallel for schedule(dynamic, 4) num_threads(r.threads)
  for (int y = 0; y < size; ++y) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    for (int x = 0; x < size; ++x) {
      const Eigen::Vector3d dir = camera.ray(x, y, size);
      RTCRayHit hit{};
      hit.ray.org_x = float(camera.eye.x()), hit.ray.org_y = float(camera.eye.y()),
      hit.ray.org_z = float(camera.eye.z());
      hit.ray.dir_x = float(dir.x()), hit.ray.dir_y = float(dir.y()), hit.ray.dir_z = float(dir.z());
      hit.ray.tnear = 0.f;
      hit.ray.tfar = std::numeric_limits<float>::infinity();
      hit.ray.mask = 0xFFFFFFFFu;
      hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(r.scene, &context, &hit);
      if (hit.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
      const std::size_t p = std::size_t(y) * std::size_t(size) + std::size_t(x);
      const int f = int(hit.hit.primID);
      const float u = hit.hit.u, v = hit.hit.v, w = 1.f - u - v;
      view.triangle[p] = f;
      view.u[p] = u, view.v[p] = v;
      view.depth[p] = float(hit.ray.tfar * dir.dot(camera.forward));
      const Eigen::Vector3d point = camera.eye + double(hit.ray.tfar) * dir;
      view.point[p] = point.cast<float>();
      Eigen::Vector3d normal;
      if (r.normals.rows() == r.mesh.num_vertices()) {
        normal = w * r.normals.row(r.mesh.triangles(f, 0)).transpose() +
                 u * r.normals.row(r.mesh.triangles(f, 1)).transpose() +
                 v * r.normals.row(r.mesh.triangles(f, 2)).transpose();
      } else {
        normal = Eigen::Vector3d(hit.hit.Ng_x, hit.hit.Ng_y, hit.hit.Ng_z);
      }
      if (normal.squaredNorm() > 0) normal.normalize();
      view.normal[p] = normal.cast<float>();
      view.grey[p] = float(0.8 * (0.6 + 0.4 * std::max(0.0, -normal.dot(dir))));
    }
  }
  return view;
}

}  // namespace twosq::render
