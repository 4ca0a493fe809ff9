// Python bindings of the native core (nanobind). The typed Python API is wmm/native.py,
// which validates every argument before it gets here; these checks are the last line.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/function.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "core.hpp"

#include <type_traits>

namespace nb = nanobind;
using namespace wmm_native;

namespace {

// d[key] as a T; a value that is not one (a number past the range of a C++ int, a wrong
// type) is refused naming the key, never as a bare std::bad_cast.
template <class T>
T cast(const nb::dict& d, const char* key) {
  try {
    return nb::cast<T>(d[key]);
  } catch (const nb::cast_error&) {
  } catch (const nb::python_error&) {
  }
  throw nb::value_error((std::string("native spec: '") + key + "' cannot be taken as " +
                         (std::is_same_v<T, int> ? "a 32-bit integer" : "the expected type") +
                         ", got " + nb::cast<std::string>(nb::repr(d[key])))
                            .c_str());
}

template <class T>
T get(const nb::dict& d, const char* key) {
  if (!d.contains(key)) throw nb::value_error((std::string("native spec: missing '") + key + "'").c_str());
  return cast<T>(d, key);
}

template <class T>
T get_or(const nb::dict& d, const char* key, T fallback) {
  return d.contains(key) ? cast<T>(d, key) : fallback;
}

ModelSpec model_spec(const nb::dict& d) {
  ModelSpec spec;
  for (nb::handle item : get<nb::list>(d, "joints")) {
    nb::dict j = nb::cast<nb::dict>(item);
    JointSpec joint;
    joint.kind = get<std::string>(j, "kind");
    joint.name = get<std::string>(j, "name");
    joint.parent = get<int>(j, "parent");
    joint.rotation = get<Eigen::Matrix3d>(j, "rotation");
    joint.translation = get<Eigen::Vector3d>(j, "translation");
    joint.axis = get<Eigen::Vector3d>(j, "axis");
    joint.mass = get<double>(j, "mass");
    joint.lever = get<Eigen::Vector3d>(j, "lever");
    joint.inertia = get<Eigen::Matrix3d>(j, "inertia");
    spec.joints.push_back(joint);
  }
  for (nb::handle item : get<nb::list>(d, "frames")) {
    nb::dict f = nb::cast<nb::dict>(item);
    FrameSpec frame;
    frame.name = get<std::string>(f, "name");
    frame.parent_joint = get<int>(f, "parent_joint");
    frame.parent_frame = get<int>(f, "parent_frame");
    frame.type = get<int>(f, "type");
    frame.rotation = get<Eigen::Matrix3d>(f, "rotation");
    frame.translation = get<Eigen::Vector3d>(f, "translation");
    spec.frames.push_back(frame);
  }
  spec.gravity = get<Eigen::Vector3d>(d, "gravity");
  spec.S = get<Matrix>(d, "S");
  spec.arm_idx_q = get<std::vector<int>>(d, "arm_idx_q");
  spec.arm_nq = get<std::vector<int>>(d, "arm_nq");
  spec.joint_idx_q = get<std::vector<int>>(d, "joint_idx_q");
  spec.joint_nq = get<std::vector<int>>(d, "joint_nq");
  spec.max_condition = get<double>(d, "max_condition");
  return spec;
}

std::vector<TaskSpec> task_specs(const nb::list& tasks) {
  std::vector<TaskSpec> out;
  for (nb::handle item : tasks) {
    nb::dict d = nb::cast<nb::dict>(item);
    TaskSpec spec;
    spec.kind = get<int>(d, "kind");
    spec.frame = get_or<int>(d, "frame", -1);
    spec.rows = get_or<std::vector<int>>(d, "rows", {});
    spec.held = get_or<bool>(d, "held", true);
    if (d.contains("target")) spec.target = get<Eigen::Matrix3d>(d, "target");
    spec.columns = get_or<std::vector<int>>(d, "columns", {});
    spec.idx_q = get_or<std::vector<int>>(d, "idx_q", {});
    spec.nq = get_or<std::vector<int>>(d, "nq", {});
    spec.wrap = get_or<std::vector<int>>(d, "wrap", {});
    spec.posture = get_or<Vector>(d, "posture", Vector());
    out.push_back(std::move(spec));
  }
  return out;
}

TrajectorySpec trajectory_spec(const nb::dict& d) {
  TrajectorySpec spec;
  spec.kind = get<int>(d, "kind");
  spec.ramp = get_or<double>(d, "ramp", 0.0);
  spec.w = get_or<double>(d, "w", 0.0);
  spec.lead = get_or<double>(d, "lead", 0.0);
  spec.a = get_or<Vector>(d, "a", Vector());
  spec.b = get_or<Vector>(d, "b", Vector());
  spec.c = get_or<Vector>(d, "c", Vector());
  spec.d = get_or<Vector>(d, "d", Vector());
  return spec;
}

LawSpec law_spec(const nb::dict& d) {
  LawSpec spec;
  spec.kind = get<int>(d, "kind");
  spec.kp = get<Vector>(d, "kp");
  spec.kd = get<Vector>(d, "kd");
  spec.ki = get_or<Vector>(d, "ki", Vector::Zero(spec.kp.size()));
  spec.null_damping = get<double>(d, "null_damping");
  spec.posture = get_or<Vector>(d, "posture", Vector());
  spec.posture_gain = get<double>(d, "posture_gain");
  spec.observer_gain = get_or<double>(d, "observer_gain", 20.0);
  spec.limits = get_or<Vector>(d, "limits", Vector());
  return spec;
}

std::vector<DisturbanceSpec> disturbances(const nb::list& items) {
  std::vector<DisturbanceSpec> out;
  for (nb::handle item : items) {
    nb::dict d = nb::cast<nb::dict>(item);
    DisturbanceSpec spec;
    spec.frame = get<int>(d, "frame");
    spec.wrench = get<Eigen::Matrix<double, 6, 1>>(d, "wrench");
    spec.start = get<double>(d, "start");
    spec.end = get<double>(d, "end");
    out.push_back(spec);
  }
  return out;
}

void check_size(const Vector& v, int size, const char* name) {
  if (v.size() != size)
    throw nb::value_error((std::string(name) + ": expected " + std::to_string(size) +
                           " entries, got " + std::to_string(v.size())).c_str());
}

// An Eigen array handed to numpy without a copy (the ndarray owns it).
template <class T>
nb::object owned(T&& value) {
  return nb::cast(std::move(value), nb::rv_policy::move);
}

// Runs `call` without the GIL; Python objects are built only after it returns.
template <class F>
auto released(F&& call) {
  nb::gil_scoped_release release;
  return call();
}

nb::dict timing(const Timing& t) {
  nb::dict d;
  d["median_ns"] = t.median;
  d["samples_ns"] = t.samples;
  return d;
}

}  // namespace

NB_MODULE(_native, m) {
  m.doc() = "The native core of wmm (terms, laws, model plant, closed loop) in C++.";
  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const InvalidArgument& e) {
      nb::object type = nb::module_::import_("wmm.exceptions").attr("InvalidArgumentError");
      PyErr_SetString(type.ptr(), e.what());
    }
  });
  nb::class_<Engine>(m, "Engine")
      .def("__init__",
           [](Engine* self, nb::dict controller, nb::dict plant, nb::list tasks,
              nb::dict trajectory, nb::dict law) {
             new (self) Engine(model_spec(controller), model_spec(plant), task_specs(tasks),
                               trajectory_spec(trajectory), law_spec(law));
           })
      .def_prop_ro("nq", &Engine::nq)
      .def_prop_ro("nv", &Engine::nv)
      .def_prop_ro("nu", &Engine::nu)
      .def_prop_ro("dim", &Engine::dim)
      .def("control_terms",
           [](Engine& e, const Vector& q, const Vector& nu, double t) {
             e.check_state(q, nu);
             Terms terms = e.control_terms(q, nu, t);
             return nb::make_tuple(terms.H, terms.h, terms.value, terms.target, terms.error,
                                   terms.error_rate, terms.J, terms.drift);
           })
      .def("torque",
           [](Engine& e, const Vector& q, const Vector& nu, double t) {
             e.check_state(q, nu);
             return e.torque(q, nu, t);
           })
      .def("reset_law", &Engine::reset_law)
      .def("forward_dynamics",
           [](Engine& e, const Vector& q, const Vector& nu, const Vector& tau) {
             e.check_state(q, nu);
             Engine::check_vector(tau, e.nu(), "tau");
             return e.forward_dynamics(q, nu, tau);
           })
      .def("rk4_step",
           [](Engine& e, const Vector& q, const Vector& nu, const Vector& tau, double t,
              double dt, nb::list wrenches) {
             e.check_state(q, nu);
             Engine::check_vector(tau, e.nu(), "tau");
             Vector q_next, nu_next;
             e.rk4_step(q, nu, tau, t, dt, disturbances(wrenches), q_next, nu_next);
             return nb::make_tuple(q_next, nu_next);
           })
      .def("run",
           [](Engine& e, nb::dict d) {
             RunSpec spec;
             spec.steps = get<int>(d, "steps");
             spec.dt = get<double>(d, "dt");
             spec.q0 = get<Vector>(d, "q0");
             spec.nu0 = get<Vector>(d, "nu0");
             check_size(spec.q0, e.nq(), "q0");
             check_size(spec.nu0, e.nu(), "nu0");
             spec.max_torque = get<double>(d, "max_torque");
             spec.max_rate = get<double>(d, "max_rate");
             spec.max_distance = get<double>(d, "max_distance");
             spec.exact_sensor = get<bool>(d, "exact_sensor");
             spec.delay = get<int>(d, "delay");
             spec.noise_q = get_or<RowMatrix>(d, "noise_q", RowMatrix());
             spec.noise_nu = get_or<RowMatrix>(d, "noise_nu", RowMatrix());
             spec.quantization = get<double>(d, "quantization");
             spec.limits = get_or<Vector>(d, "limits", Vector());
             spec.rate_limit = get<double>(d, "rate_limit");
             spec.lag = get<double>(d, "lag");
             spec.disturbances = disturbances(get<nb::list>(d, "disturbances"));
             spec.shared = get<bool>(d, "shared");
             spec.check_every = get_or<int>(d, "check_every", 250);
             if (spec.noise_q.size() && spec.noise_q.rows() != spec.steps + 1)
               throw nb::value_error("noise_q: expected steps + 1 rows");
             if (spec.noise_nu.size() && spec.noise_nu.rows() != spec.steps + 1)
               throw nb::value_error("noise_nu: expected steps + 1 rows");
             std::string interrupt_type;
             auto interrupted = [&interrupt_type](std::string& why) {
               nb::gil_scoped_acquire acquire;
               if (PyErr_CheckSignals() == 0) return false;
               nb::python_error error;  // takes and clears the exception the handler raised
               interrupt_type = nb::cast<std::string>(error.type().attr("__name__"));
               why = nb::cast<std::string>(nb::str(error.value()));
               return true;
             };
             RunOutput out;
             {
               nb::gil_scoped_release release;
               out = e.run(spec, interrupted);
             }
             nb::dict r;
             r["count"] = out.count;
             r["status"] = out.status;
             r["message"] = out.message;
             r["interrupt_type"] = interrupt_type;
             r["failed_at"] = out.failed_at;
             r["condition"] = out.condition;
             r["limit"] = out.limit;
             r["what"] = out.what;
             r["t"] = owned(std::move(out.t));
             r["q"] = owned(std::move(out.q));
             r["nu"] = owned(std::move(out.nu));
             r["tau"] = owned(std::move(out.tau));
             r["tau_commanded"] = owned(std::move(out.tau_commanded));
             r["x"] = owned(std::move(out.x));
             r["xd"] = owned(std::move(out.xd));
             r["error"] = owned(std::move(out.error));
             r["q_measured"] = owned(std::move(out.q_measured));
             r["nu_measured"] = owned(std::move(out.nu_measured));
             r["law_series"] = owned(std::move(out.law_series));
             r["max_lateral_velocity"] = out.max_lateral_velocity;
             r["saturated_steps"] = out.saturated_steps;
             r["elapsed"] = out.elapsed;
             r["started"] = out.started;
             return r;
           })
      .def("time_step", [](Engine& e, const RowMatrix& Q, const RowMatrix& NU, int rounds) {
        return timing(released([&] { return e.time_step(Q, NU, rounds); }));
      })
      .def("time_step_floor", [](Engine& e, const RowMatrix& Q, const RowMatrix& NU, int rounds) {
        return timing(released([&] { return e.time_step_floor(Q, NU, rounds); }));
      })
      .def("time_forward_dynamics", [](Engine& e, const RowMatrix& Q, const RowMatrix& NU,
                                       const RowMatrix& TAU, int rounds) {
        return timing(released([&] { return e.time_forward_dynamics(Q, NU, TAU, rounds); }));
      })
      .def("time_forward_dynamics_floor", [](Engine& e, const RowMatrix& Q, const RowMatrix& NU,
                                             int rounds) {
        return timing(released([&] { return e.time_forward_dynamics_floor(Q, NU, rounds); }));
      })
      .def("time_rk4", [](Engine& e, const RowMatrix& Q, const RowMatrix& NU,
                          const RowMatrix& TAU, int rounds) {
        return timing(released([&] { return e.time_rk4(Q, NU, TAU, rounds); }));
      })
      .def("time_rk4_floor", [](Engine& e, const RowMatrix& Q, const RowMatrix& NU, int rounds) {
        return timing(released([&] { return e.time_rk4_floor(Q, NU, rounds); }));
      })
      .def("time_run_floor", [](Engine& e, const RowMatrix& Q, const RowMatrix& NU) {
        nb::gil_scoped_release release;
        return e.time_run_floor(Q, NU);
      });
}
