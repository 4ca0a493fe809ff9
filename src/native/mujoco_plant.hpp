// The MuJoCo plant (wmm.sim.plants.mujoco.MuJoCoPlant) stepped from the native loop.
//
// The Python plant builds MuJoCo's model and data and resets them; the engine then steps
// them here, through MuJoCo's C API, read from the very library the Python module loaded
// (its functions found at run time: no link to one MuJoCo version). The structures' layout
// is the one of the headers the core was compiled with; MujocoPlant refuses a library of
// another version. Free of MuJoCo's headers itself: the plant lives behind a pointer.
#pragma once

#include "specs.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace wmm_native {

// Whether the core was compiled with MuJoCo's headers, and their version (mj_version()).
bool mujoco_compiled();
int mujoco_header_version();

class MujocoPlant {
 public:
  // Throws InvalidArgument when the core has no MuJoCo, or the library is of another version.
  explicit MujocoPlant(const MujocoSpec& spec);
  ~MujocoPlant();
  MujocoPlant(const MujocoPlant&) = delete;
  MujocoPlant& operator=(const MujocoPlant&) = delete;

  // The columns of one sample's observations: slip_lateral, slip_longitudinal (right,
  // left), contact_normal (normals), tilt, ee_world (3).
  int observed_size() const;
  // The measured state now: the platform pose at P, the encoders (wmm's q, nu).
  void read(Vector& q, Vector& nu) const;
  // What the reduced model lacks, now, into `row` (observed_size() entries).
  void observe(double* row) const;
  // Hold tau for dt (substeps of MuJoCo), with the wrenches active at t; throws a Failure
  // ("diverged") on a bad value or a state that is no longer finite.
  void step(const Vector& tau, double t, double dt,
            const std::vector<DisturbanceSpec>& disturbances);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace wmm_native
