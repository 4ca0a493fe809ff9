// The MuJoCo plant stepped from the native loop: see mujoco_plant.hpp. Each function names
// the Python method it mirrors (wmm/sim/plants/mujoco.py).
#include "mujoco_plant.hpp"

#include "linalg.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <stdexcept>

#ifdef WMM_MUJOCO
#include <dlfcn.h>
#include <mujoco/mujoco.h>
#endif

namespace wmm_native {

#ifndef WMM_MUJOCO
bool mujoco_compiled() { return false; }
int mujoco_header_version() { return 0; }

struct MujocoPlant::Impl {};

MujocoPlant::MujocoPlant(const MujocoSpec&) {
  throw InvalidArgument("mujoco: the native core was built without MuJoCo's headers");
}
MujocoPlant::~MujocoPlant() = default;
int MujocoPlant::observed_size() const { return 0; }
void MujocoPlant::read(Vector&, Vector&) const {}
void MujocoPlant::observe(double*) const {}
void MujocoPlant::step(const Vector&, double, double, const std::vector<DisturbanceSpec>&) {}

#else
bool mujoco_compiled() { return true; }
int mujoco_header_version() { return mjVERSION_HEADER; }

namespace {
// MuJoCo's functions, found in the library the Python module loaded.
struct Api {
  int (*version)() = nullptr;
  void (*step)(const mjModel*, mjData*) = nullptr;
  void (*forward)(const mjModel*, mjData*) = nullptr;
  void (*kinematics)(const mjModel*, mjData*) = nullptr;
  void (*com_pos)(const mjModel*, mjData*) = nullptr;
  void (*object_velocity)(const mjModel*, const mjData*, int, int, mjtNum*, int) = nullptr;
  void (*contact_force)(const mjModel*, const mjData*, int, mjtNum*) = nullptr;
  const char* (*warning_text)(int, size_t) = nullptr;
};

template <class F>
void find(void* library, const char* name, F& function) {
  function = reinterpret_cast<F>(dlsym(library, name));
  if (function == nullptr)
    throw InvalidArgument(std::string("mujoco: the library has no ") + name);
}
}  // namespace

struct MujocoPlant::Impl {
  MujocoSpec spec;
  Api api;
  void* library = nullptr;
  const mjModel* m = nullptr;
  mjData* d = nullptr;
  int warnings = 0;  // the bad warnings counted so far

  int bad_count() const {
    int count = 0;
    for (int kind : spec.bad_warnings) count += d->warning[kind].number;
    return count;
  }
};

MujocoPlant::MujocoPlant(const MujocoSpec& spec) : impl_(new Impl) {
  auto& p = *impl_;
  p.spec = spec;
  // the library is already loaded by the Python module: take that one, load nothing new
  p.library = dlopen(spec.library.c_str(), RTLD_NOW | RTLD_NOLOAD);
  if (p.library == nullptr)
    throw InvalidArgument("mujoco: the library " + spec.library + " is not loaded");
  find(p.library, "mj_version", p.api.version);
  if (p.api.version() != mjVERSION_HEADER) {
    const int loaded = p.api.version();
    dlclose(p.library);
    p.library = nullptr;
    throw InvalidArgument("mujoco: the native core was built with MuJoCo " +
                          std::to_string(mjVERSION_HEADER) + ", the loaded one is " +
                          std::to_string(loaded));
  }
  find(p.library, "mj_step", p.api.step);
  find(p.library, "mj_forward", p.api.forward);
  find(p.library, "mj_kinematics", p.api.kinematics);
  find(p.library, "mj_comPos", p.api.com_pos);
  find(p.library, "mj_objectVelocity", p.api.object_velocity);
  find(p.library, "mj_contactForce", p.api.contact_force);
  find(p.library, "mju_warningText", p.api.warning_text);
  p.m = reinterpret_cast<const mjModel*>(spec.model);
  p.d = reinterpret_cast<mjData*>(spec.data);
  p.warnings = p.bad_count();
}

MujocoPlant::~MujocoPlant() {
  if (impl_ && impl_->library != nullptr) dlclose(impl_->library);
}

int MujocoPlant::observed_size() const { return 1 + 2 + impl_->spec.normals + 4 + 1 + 3; }

// MuJoCoPlant._read
void MujocoPlant::read(Vector& q, Vector& nu) const {
  const auto& p = *impl_;
  const mjtNum* qpos = p.d->qpos;
  const double w = qpos[3], x = qpos[4], y = qpos[5], z = qpos[6];
  const double heading = std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
  q[0] = qpos[0];
  q[1] = qpos[1];
  q[2] = std::cos(heading);
  q[3] = std::sin(heading);
  for (std::size_t j = 0; j < p.spec.joint_qpos.size(); ++j) {
    const double angle = qpos[p.spec.joint_qpos[j]];
    const int idx = p.spec.joint_idx_q[j];
    if (p.spec.joint_nq[j] == 1) {
      q[idx] = angle;
    } else {
      q[idx] = std::cos(angle);
      q[idx + 1] = std::sin(angle);
    }
  }
  for (std::size_t i = 0; i < p.spec.nu_dof.size(); ++i) nu[i] = p.d->qvel[p.spec.nu_dof[i]];
}

// MuJoCoPlant.observe (and _contact_forces): everything at the state the plant reports
void MujocoPlant::observe(double* row) const {
  const auto& p = *impl_;
  p.api.forward(p.m, p.d);
  const mjtNum* R = p.d->xmat + 9;  // the platform, body 1 (row-major)
  mjtNum velocity[6];
  p.api.object_velocity(p.m, p.d, mjOBJ_XBODY, 1, velocity, 1);  // in the platform's frame
  row[0] = velocity[4];
  const double heading[3] = {R[0], R[3], R[6]};
  for (int k = 0; k < 2; ++k) {
    p.api.object_velocity(p.m, p.d, mjOBJ_XBODY, p.spec.wheel_body[k], velocity, 0);
    const double ground = velocity[3] * heading[0] + velocity[4] * heading[1] +
                          velocity[5] * heading[2];
    row[1 + k] = p.spec.wheel_radius[k] * p.d->qvel[p.spec.wheel_dof[k]] - ground;
  }
  const int n = p.spec.normals;
  double* normals = row + 3;
  double* longitudinal = normals + n;  // the wheels', in the platform's axes
  double* lateral = longitudinal + 2;
  for (int i = 0; i < n; ++i) normals[i] = 0.0;
  for (int i = 0; i < 2; ++i) longitudinal[i] = lateral[i] = 0.0;
  const double norm = std::hypot(R[0], R[3]);
  const double cos = R[0] / norm, sin = R[3] / norm;
  mjtNum force[6];
  const int geoms = static_cast<int>(p.spec.geom_slot.size());
  for (int i = 0; i < p.d->ncon; ++i) {
    const mjContact& contact = p.d->contact[i];
    const int first = contact.geom[0], second = contact.geom[1];
    if (first != p.spec.floor_geom && second != p.spec.floor_geom) continue;
    const int robot_geom = first == p.spec.floor_geom ? second : first;
    const double sign = first == p.spec.floor_geom ? 1.0 : -1.0;
    const int slot = robot_geom >= 0 && robot_geom < geoms ? p.spec.geom_slot[robot_geom] : -1;
    if (slot < 0) continue;  // neither a wheel nor a caster
    p.api.contact_force(p.m, p.d, i, force);
    normals[slot] += force[0];
    if (slot >= 2) continue;  // a caster's tangential force is not recorded
    const mjtNum* F = contact.frame;  // rows: the normal, then the two tangents
    double world[3];
    for (int r = 0; r < 3; ++r)
      world[r] = sign * (F[r] * force[0] + F[3 + r] * force[1] + F[6 + r] * force[2]);
    longitudinal[slot] += cos * world[0] + sin * world[1];
    lateral[slot] += -sin * world[0] + cos * world[1];
  }
  row[3 + n + 4] = std::acos(std::max(-1.0, std::min(1.0, R[8])));
  const mjtNum* ee = p.d->site_xpos + 3 * p.spec.ee_site;
  row[4 + n + 4] = ee[0];
  row[5 + n + 4] = ee[1];
  row[6 + n + 4] = ee[2];
}

// MuJoCoPlant.step (and _push)
void MujocoPlant::step(const Vector& tau, double t, double dt,
                       const std::vector<DisturbanceSpec>& disturbances) {
  auto& p = *impl_;
  mjData* d = p.d;
  // the model's timestep is the Python plant's (dt / substeps), set before the run
  for (std::size_t a = 0; a < p.spec.actuator_tau.size(); ++a)
    d->ctrl[a] = tau[p.spec.actuator_tau[a]];
  for (int i = 0; i < 6 * p.m->nbody; ++i) d->xfrc_applied[i] = 0.0;
  for (std::size_t w = 0; w < disturbances.size(); ++w) {
    const auto& wrench = disturbances[w];
    if (!(wrench.start <= t && t < wrench.end)) continue;
    const int body = p.spec.disturbance_body[w];
    const mjtNum* x = d->xpos + 3 * body;
    const mjtNum* X = d->xmat + 9 * body;
    const mjtNum* c = d->xipos + 3 * body;
    const Eigen::Vector3d& local = p.spec.disturbance_point[w];
    Eigen::Vector3d point;
    for (int r = 0; r < 3; ++r)
      point[r] = x[r] + X[3 * r] * local[0] + X[3 * r + 1] * local[1] + X[3 * r + 2] * local[2];
    const Eigen::Vector3d force = wrench.wrench.head<3>(), torque = wrench.wrench.tail<3>();
    const Eigen::Vector3d arm(point[0] - c[0], point[1] - c[1], point[2] - c[2]);
    const Eigen::Vector3d moment = torque + arm.cross(force);
    mjtNum* applied = d->xfrc_applied + 6 * body;
    for (int r = 0; r < 3; ++r) {
      applied[r] += force[r];
      applied[3 + r] += moment[r];
    }
  }
  for (int s = 0; s < p.spec.substeps; ++s) {
    const double before = d->time;  // a warning inside mj_step prints the time it started at
    p.api.step(p.m, d);
    const int count = p.bad_count();
    if (count != p.warnings) {
      p.warnings = count;
      std::string text;
      for (int kind : p.spec.bad_warnings) {
        if (d->warning[kind].number > 0) {
          char buffer[64];
          std::snprintf(buffer, sizeof buffer, " Time = %.4f.", before);
          text = std::string(p.api.warning_text(kind, d->warning[kind].lastinfo)) + buffer;
        }
      }
      throw Failure("diverged", "MuJoCo reported a bad value at t = " + format6(d->time) +
                                    " s (it would reset the state, or zero the controls, and "
                                    "carry on): " + text);
    }
  }
  for (int i = 0; i < p.m->nq; ++i)
    if (!std::isfinite(d->qpos[i]))
      throw Failure("diverged", "MuJoCo's state is no longer finite at t = " +
                                    format6(d->time) + " s");
  for (int i = 0; i < p.m->nv; ++i)
    if (!std::isfinite(d->qvel[i]))
      throw Failure("diverged", "MuJoCo's state is no longer finite at t = " +
                                    format6(d->time) + " s");
  p.api.kinematics(p.m, d);  // mj_step leaves positions at the pre-step state
  p.api.com_pos(p.m, d);
  (void)dt;
}
#endif

}  // namespace wmm_native
