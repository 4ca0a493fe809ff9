// Python bindings of the native core (nanobind): the kinds as enumerations, the descriptions
// and records as classes with named fields, the engine, and the timings (submodule `bench`).
// The typed Python API is wmm/native.py, which validates every argument before it gets
// here; these checks are the last line.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/function.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "mujoco_plant.hpp"

#include "bench.hpp"
#include "engine.hpp"
#include "linalg.hpp"
#include "specs.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

namespace nb = nanobind;
using namespace nb::literals;
using namespace wmm_native;

namespace {

template <class T>
struct is_list : std::false_type {};
template <class T>
struct is_list<std::vector<T>> : std::true_type {
  using element = T;
};

template <class T>
std::string bound_name() {
  return nb::cast<std::string>(nb::type<T>().attr("__name__"));
}

// What a field of type T takes, for the message that refuses a value.
template <class T>
std::string expected() {
  if constexpr (std::is_same_v<T, int>) {
    return "a 32-bit integer";
  } else if constexpr (std::is_same_v<T, double>) {
    return "a real number";
  } else if constexpr (std::is_same_v<T, bool>) {
    return "True or False";
  } else if constexpr (std::is_same_v<T, std::string>) {
    return "a string";
  } else if constexpr (std::is_same_v<T, std::uintptr_t>) {
    return "an address (an integer >= 0)";
  } else if constexpr (std::is_enum_v<T>) {
    return "a " + bound_name<T>();
  } else if constexpr (is_list<T>::value) {
    using E = typename is_list<T>::element;
    if constexpr (std::is_same_v<E, int>) return "a list of 32-bit integers";
    else if constexpr (std::is_same_v<E, double>) return "a list of real numbers";
    else if constexpr (std::is_base_of_v<Eigen::EigenBase<E>, E>) return "a list of 3-vectors";
    else return "a list of " + bound_name<E>();
  } else if constexpr (!std::is_base_of_v<Eigen::EigenBase<T>, T>) {  // a bound structure
    return "a " + bound_name<T>();
  } else {  // an Eigen array
    constexpr int rows = T::RowsAtCompileTime, cols = T::ColsAtCompileTime;
    if constexpr (cols == 1)
      return rows == Eigen::Dynamic ? std::string("a vector of real numbers")
                                    : std::to_string(rows) + " real numbers";
    else if constexpr (rows == Eigen::Dynamic)
      return "a matrix of real numbers";
    else
      return "a " + std::to_string(rows) + " x " + std::to_string(cols) +
             " matrix of real numbers";
  }
}

// `value` as a T; a value that is not one (a number past the range of a C++ int, a wrong
// type) is refused naming the field, never as a bare std::bad_cast.
template <class T>
T converted(nb::handle value, const char* field) {
  T out;
  if (nb::try_cast<T>(value, out)) return out;
  throw nb::value_error((std::string("native spec: '") + field + "' cannot be taken as " +
                         expected<T>() + ", got " + nb::cast<std::string>(nb::repr(value)))
                            .c_str());
}

// A description's class: built empty, then field by field (each read back as a copy).
template <class S>
struct Spec {
  nb::class_<S> cls;

  Spec(nb::module_& m, const char* name, const char* doc) : cls(m, name, doc) {
    cls.def(nb::init<>());
  }

  template <class D>
  Spec& field(const char* name, D S::*member) {
    cls.def_prop_rw(
        name, [member](const S& s) { return s.*member; },
        [member, name](S& s, nb::handle value) { s.*member = converted<D>(value, name); },
        nb::for_setter(nb::arg("value").none()));  // None too, refused by `converted`
    return *this;
  }
};

// A record's class: read-only fields, the arrays as views that keep the record alive.
template <class S>
struct Record {
  nb::class_<S> cls;

  Record(nb::module_& m, const char* name, const char* doc) : cls(m, name, doc) {}

  template <class D>
  Record& field(const char* name, D S::*member) {
    cls.def_ro(name, member);
    return *this;
  }
};

// record["name"] as record.name: wmm.loop reads the run's record and the law's kind by key.
template <class S>
void by_key(nb::class_<S>& cls) {
  cls.def("__getitem__", [](nb::handle self, const std::string& key) {
    if (key.empty() || key[0] == '_' || !nb::hasattr(self, key.c_str()))
      throw nb::key_error(key.c_str());
    return nb::borrow(self.attr(key.c_str()));
  });
}

// Wraps a Python law as the engine's PythonLaw (wmm.sim.law.NativeLaw, whose docstring is the
// contract; the interpreter's lock is held for the whole run). Each call fills the array of
// the current views with, in C order, q, nu, v, Hbar, Cbar nu + Gbar, Gbar, the stack's
// value, target, e, edot, J and drift, and, when J is square, J^-1 and its 1-norm condition
// number (+inf when singular); enters the state's cache and J's inverse; calls
// compute(t, state) and takes the torque back. The views serve the next call while the
// reference counts of everything handed to the law are those before the call; otherwise
// the next call gets new ones (what the law kept keeps its values). An exception the law
// raises is kept in `raised` (as `failed` makes it).
PythonLaw python_law(nb::object hooks, nb::object& raised, int nu) {
  struct Block {
    nb::object views, compute, factored, failed, torques, after, ndarray, float64;
    nb::object key_H, key_h, key_g, stack_key;
    nb::object state, terms, H, h, g, inverse, watched;  // the current views
    nb::object J, J_key;                                // the stack's J and id(J)
    nb::str cache_name{"_cache"}, kinematics_name{"_kinematics"}, dynamics_name{"_dynamics"};
    nb::str dtype_name{"dtype"}, shape_name{"shape"};
    double* data = nullptr;
    std::size_t size = 0;
    std::vector<Py_ssize_t> counts;  // of `watched` before the law (empty: not yet taken)
    std::vector<double> work;
    Matrix inverse_J;

    void renew() {  // new views (wmm.sim.law.NativeLaw.views)
      nb::tuple fresh = nb::borrow<nb::tuple>(views());
      const auto array = nb::cast<nb::ndarray<double, nb::ndim<1>, nb::c_contig>>(fresh[0]);
      data = array.data();
      size = array.shape(0);
      state = fresh[1], terms = fresh[2], H = fresh[3], h = fresh[4], g = fresh[5];
      inverse = fresh[6], watched = fresh[7];
      J = nb::borrow<nb::tuple>(terms)[4];
      J_key = nb::steal(PyLong_FromVoidPtr(J.ptr()));
      counts.clear();
    }
    bool kept() const {  // whether a count moved
      std::size_t i = 0;
      for (nb::handle object : nb::borrow<nb::tuple>(watched))
        if (Py_REFCNT(object.ptr()) != counts[i++]) return true;
      return false;
    }
  };
  auto b = std::make_shared<Block>();
  b->views = hooks.attr("views"), b->compute = hooks.attr("compute");
  b->factored = hooks.attr("factored"), b->failed = hooks.attr("failed");
  b->torques = hooks.attr("torques"), b->after = hooks.attr("after");
  b->ndarray = hooks.attr("ndarray"), b->float64 = hooks.attr("float64");
  nb::tuple keys = nb::borrow<nb::tuple>(hooks.attr("keys"));
  b->key_H = keys[0], b->key_h = keys[1], b->key_g = keys[2], b->stack_key = keys[3];
  b->renew();
  return [b, &raised, nu](int k, double t, const Vector& q, const Vector& n, const Vector& v,
                          const Terms& terms, Vector& tau) {
    Block& m = *b;
    const bool square = terms.J.rows() == terms.J.cols();
    double condition = 0.0;
    if (square) condition = inverse_condition(terms.J, m.work, m.inverse_J);
    try {
      const auto size = static_cast<std::size_t>(
          q.size() + n.size() + v.size() + terms.H.size() + terms.h.size() + terms.g.size() +
          4 * terms.value.size() + terms.J.size() + terms.drift.size() +
          (square ? terms.J.size() + 1 : 0));
      if (m.size != size) throw std::invalid_argument("the law's array has a wrong size");
      double* at = m.data;
      auto put = [&at](const auto& x) {  // row by row: C order
        for (Eigen::Index i = 0; i < x.rows(); ++i)
          for (Eigen::Index j = 0; j < x.cols(); ++j) *at++ = x(i, j);
      };
      put(q), put(n), put(v), put(terms.H), put(terms.h), put(terms.g), put(terms.value);
      put(terms.target), put(terms.error), put(terms.error_rate), put(terms.J), put(terms.drift);
      if (square) {
        if (std::isfinite(condition)) put(m.inverse_J);
        else at = std::fill_n(at, terms.J.size(), std::numeric_limits<double>::quiet_NaN());
        *at++ = condition;
      }
      // the state's cache: what the core computed of it (wmm.dynamics.terms' keys)
      nb::object time = nb::float_(t);
      nb::dict cache;
      cache[m.key_H] = m.H, cache[m.key_h] = m.h, cache[m.key_g] = m.g;
      cache[nb::make_tuple(m.stack_key, time)] = m.terms;
      if (m.state.attr(m.kinematics_name).is_none() && m.state.attr(m.dynamics_name).is_none())
        nb::setattr(m.state, m.cache_name, cache);
      else  // the law computed kinematics on it: the data go back to the pool
        m.state.attr("refill")(m.state.attr("q"), m.state.attr("nu"), m.state.attr("v"), cache);
      // J's inverse for terms.factor_task_jacobian, entered for the call and removed after
      struct Entered {
        PyObject *dict = nullptr, *key = nullptr;
        ~Entered() {
          if (key != nullptr && PyObject_DelItem(dict, key) != 0) PyErr_Clear();
        }
      } entered;
      if (square) {
        m.factored[m.J_key] = nb::make_tuple(m.J, m.inverse, condition);
        entered.dict = m.factored.ptr(), entered.key = m.J_key.ptr();
      }
      if (m.counts.empty())
        for (nb::handle object : nb::borrow<nb::tuple>(m.watched))
          m.counts.push_back(Py_REFCNT(object.ptr()));
      const Py_ssize_t cache_count = Py_REFCNT(cache.ptr());  // this and the state's
      nb::object out;
      try {
        out = m.compute(time, m.state);
      } catch (nb::python_error& error) {
        raised = m.failed(nb::borrow(error.value()));
        throw LawRaised();
      }
      bool plain = out.type().is(m.ndarray) && out.attr(m.dtype_name).is(m.float64);
      if (plain) {
        nb::tuple shape = nb::borrow<nb::tuple>(out.attr(m.shape_name));
        plain = shape.size() == 1 && nb::cast<Py_ssize_t>(shape[0]) == nu;
      }
      if (!plain) out = m.torques(out, time);  // converts, or raises naming what it got
      tau = nb::cast<Vector>(out);
      out.reset();  // (a torque that is one of the law's inputs is no reference kept)
      const bool kept = m.kept() || Py_REFCNT(cache.ptr()) != cache_count;
      if (square) {
        entered.key = nullptr;
        if (PyObject_DelItem(m.factored.ptr(), m.J_key.ptr()) != 0) throw nb::python_error();
      }
      if (kept) m.renew();  // the law kept one: new ones next
      if (!m.after.is_none()) {
        try {
          m.after(k);
        } catch (nb::python_error& error) {  // the law's observe(), as the Python loop tags it
          raised = m.failed(nb::borrow(error.value()));
          throw LawRaised();
        }
      }
    } catch (LawRaised&) {
      throw;
    } catch (nb::python_error& error) {
      raised = nb::borrow(error.value());
      throw LawRaised();
    } catch (const std::exception& error) {  // a torque nanobind cannot take
      raised = nb::module_::import_("builtins").attr("TypeError")(error.what());
      throw LawRaised();
    }
  };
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

  // ------------------------------------------------------------------------- the kinds
  nb::enum_<TaskKind>(m, "TaskKind", "A task of wmm.tasks.")
      .value("position", TaskKind::position)
      .value("orientation", TaskKind::orientation)
      .value("posture", TaskKind::posture);
  nb::enum_<TrajectoryKind>(m, "TrajectoryKind", "A trajectory of wmm.trajectories, or none.")
      .value("none", TrajectoryKind::none)
      .value("line", TrajectoryKind::line)
      .value("circle", TrajectoryKind::circle)
      .value("figure_eight", TrajectoryKind::figure_eight)
      .value("spline", TrajectoryKind::spline);
  nb::enum_<LawKind>(m, "LawKind", "A law of controllers (an IntEnum: wmm.loop maps its value).",
                     nb::is_arithmetic())
      .value("computed_torque", LawKind::computed_torque)
      .value("integral", LawKind::integral)
      .value("observer", LawKind::observer)
      .value("qp", LawKind::qp)
      .value("adaptive", LawKind::adaptive);

  // ------------------------------------------------------------------------- descriptions
  Spec<JointSpec>(m, "JointSpec", "One joint of a model, as Pinocchio describes it.")
      .field("kind", &JointSpec::kind)
      .field("name", &JointSpec::name)
      .field("parent", &JointSpec::parent)
      .field("rotation", &JointSpec::rotation)
      .field("translation", &JointSpec::translation)
      .field("axis", &JointSpec::axis)
      .field("mass", &JointSpec::mass)
      .field("lever", &JointSpec::lever)
      .field("inertia", &JointSpec::inertia);
  Spec<FrameSpec>(m, "FrameSpec", "One frame of a model.")
      .field("name", &FrameSpec::name)
      .field("parent_joint", &FrameSpec::parent_joint)
      .field("parent_frame", &FrameSpec::parent_frame)
      .field("type", &FrameSpec::type)
      .field("rotation", &FrameSpec::rotation)
      .field("translation", &FrameSpec::translation);
  Spec<ModelSpec>(m, "ModelSpec", "A robot: its model, S and the coordinates of its joints.")
      .field("joints", &ModelSpec::joints)
      .field("frames", &ModelSpec::frames)
      .field("gravity", &ModelSpec::gravity)
      .field("S", &ModelSpec::S)
      .field("arm_idx_q", &ModelSpec::arm_idx_q)
      .field("arm_nq", &ModelSpec::arm_nq)
      .field("joint_idx_q", &ModelSpec::joint_idx_q)
      .field("joint_nq", &ModelSpec::joint_nq);
  Spec<TaskSpec>(m, "TaskSpec", "One task of a bound stack.")
      .field("kind", &TaskSpec::kind)
      .field("frame", &TaskSpec::frame)
      .field("rows", &TaskSpec::rows)
      .field("held", &TaskSpec::held)
      .field("target", &TaskSpec::target)
      .field("columns", &TaskSpec::columns)
      .field("idx_q", &TaskSpec::idx_q)
      .field("nq", &TaskSpec::nq)
      .field("wrap", &TaskSpec::wrap)
      .field("posture", &TaskSpec::posture);
  Spec<TrajectorySpec>(m, "TrajectorySpec", "A trajectory by its precomputed constants.")
      .field("kind", &TrajectorySpec::kind)
      .field("ramp", &TrajectorySpec::ramp)
      .field("w", &TrajectorySpec::w)
      .field("lead", &TrajectorySpec::lead)
      .field("a", &TrajectorySpec::a)
      .field("b", &TrajectorySpec::b)
      .field("c", &TrajectorySpec::c)
      .field("d", &TrajectorySpec::d)
      .field("breaks", &TrajectorySpec::breaks)
      .field("coefficients", &TrajectorySpec::coefficients);
  by_key(Spec<LawSpec>(m, "LawSpec", "A law and its parameters (readable by key too).")
             .field("kind", &LawSpec::kind)
             .field("kp", &LawSpec::kp)
             .field("kd", &LawSpec::kd)
             .field("ki", &LawSpec::ki)
             .field("null_damping", &LawSpec::null_damping)
             .field("posture", &LawSpec::posture)
             .field("posture_gain", &LawSpec::posture_gain)
             .field("observer_gain", &LawSpec::observer_gain)
             .field("payload_joint", &LawSpec::payload_joint)
             .field("forgetting_time", &LawSpec::forgetting_time)
             .field("initial_covariance", &LawSpec::initial_covariance)
             .field("max_offset", &LawSpec::max_offset)
             .field("limits", &LawSpec::limits)
             .field("max_condition", &LawSpec::max_condition)
             .field("dt", &LawSpec::dt)
             .field("torque_lower", &LawSpec::torque_lower)
             .field("torque_upper", &LawSpec::torque_upper)
             .field("position_index", &LawSpec::position_index)
             .field("position_lower", &LawSpec::position_lower)
             .field("position_upper", &LawSpec::position_upper)
             .field("velocity_limits", &LawSpec::velocity_limits)
             .field("max_acceleration", &LawSpec::max_acceleration)
             .field("row_levels", &LawSpec::row_levels)
             .field("row_weights", &LawSpec::row_weights)
             .field("traction_mu", &LawSpec::traction_mu)
             .field("min_normal", &LawSpec::min_normal)
             .field("contact_map", &LawSpec::contact_map)
             .cls);
  Spec<DisturbanceSpec>(m, "DisturbanceSpec", "A wrench on a frame over [start, end).")
      .field("frame", &DisturbanceSpec::frame)
      .field("wrench", &DisturbanceSpec::wrench)
      .field("start", &DisturbanceSpec::start)
      .field("end", &DisturbanceSpec::end);
  Spec<MujocoSpec>(m, "MujocoSpec",
                   "A MuJoCo plant the loop steps (wmm.sim.plants.mujoco.MuJoCoPlant).")
      .field("library", &MujocoSpec::library)
      .field("model", &MujocoSpec::model)
      .field("data", &MujocoSpec::data)
      .field("substeps", &MujocoSpec::substeps)
      .field("actuator_tau", &MujocoSpec::actuator_tau)
      .field("joint_qpos", &MujocoSpec::joint_qpos)
      .field("joint_idx_q", &MujocoSpec::joint_idx_q)
      .field("joint_nq", &MujocoSpec::joint_nq)
      .field("nu_dof", &MujocoSpec::nu_dof)
      .field("wheel_body", &MujocoSpec::wheel_body)
      .field("wheel_dof", &MujocoSpec::wheel_dof)
      .field("wheel_radius", &MujocoSpec::wheel_radius)
      .field("geom_slot", &MujocoSpec::geom_slot)
      .field("floor_geom", &MujocoSpec::floor_geom)
      .field("normals", &MujocoSpec::normals)
      .field("ee_site", &MujocoSpec::ee_site)
      .field("bad_warnings", &MujocoSpec::bad_warnings)
      .field("disturbance_body", &MujocoSpec::disturbance_body)
      .field("disturbance_point", &MujocoSpec::disturbance_point)
      .field("truth", &MujocoSpec::truth)
      .field("wrench_to_forces", &MujocoSpec::wrench_to_forces);
  m.def("mujoco_compiled", &mujoco_compiled,
        "Whether the core was built with MuJoCo's headers (it can step the MuJoCo plant).");
  m.def("mujoco_header_version", &mujoco_header_version,
        "The MuJoCo version (mj_version()) the core was built with, 0 without.");

  Spec<RunSpec>(m, "RunSpec", "A closed-loop run: its length, envelope, sensor and motors.")
      .field("steps", &RunSpec::steps)
      .field("dt", &RunSpec::dt)
      .field("q0", &RunSpec::q0)
      .field("nu0", &RunSpec::nu0)
      .field("max_torque", &RunSpec::max_torque)
      .field("max_rate", &RunSpec::max_rate)
      .field("max_distance", &RunSpec::max_distance)
      .field("exact_sensor", &RunSpec::exact_sensor)
      .field("delay", &RunSpec::delay)
      .field("noise_q", &RunSpec::noise_q)
      .field("noise_nu", &RunSpec::noise_nu)
      .field("quantization", &RunSpec::quantization)
      .field("limits", &RunSpec::limits)
      .field("rate_limit", &RunSpec::rate_limit)
      .field("lag", &RunSpec::lag)
      .field("disturbances", &RunSpec::disturbances)
      .field("shared", &RunSpec::shared)
      .field("continuous", &RunSpec::continuous)
      .field("check_every", &RunSpec::check_every)
      .field("mujoco", &RunSpec::mujoco);

  // ------------------------------------------------------------------------- records
  by_key(Record<RunOutput>(m, "RunOutput", "A run's record (readable by key too).")
             .field("count", &RunOutput::count)
             .field("status", &RunOutput::status)
             .field("message", &RunOutput::message)
             .field("interrupt_type", &RunOutput::interrupt_type)
             .field("failed_at", &RunOutput::failed_at)
             .field("condition", &RunOutput::condition)
             .field("limit", &RunOutput::limit)
             .field("what", &RunOutput::what)
             .field("t", &RunOutput::t)
             .field("q", &RunOutput::q)
             .field("nu", &RunOutput::nu)
             .field("tau", &RunOutput::tau)
             .field("tau_commanded", &RunOutput::tau_commanded)
             .field("x", &RunOutput::x)
             .field("xd", &RunOutput::xd)
             .field("error", &RunOutput::error)
             .field("q_measured", &RunOutput::q_measured)
             .field("nu_measured", &RunOutput::nu_measured)
             .field("law_series", &RunOutput::law_series)
             .field("observed", &RunOutput::observed)
             .field("max_lateral_velocity", &RunOutput::max_lateral_velocity)
             .field("saturated_steps", &RunOutput::saturated_steps)
             .field("elapsed", &RunOutput::elapsed)
             .field("started", &RunOutput::started)
             .cls);
  Record<Timing>(m, "Timing", "Timings measured inside C++ [ns per call].")
      .field("median_ns", &Timing::median_ns)
      .field("samples_ns", &Timing::samples_ns);

  // ------------------------------------------------------------------------- the engine
  nb::class_<Engine>(m, "Engine")
      .def(nb::init<const ModelSpec&, const ModelSpec&, std::vector<TaskSpec>, TrajectorySpec,
                    LawSpec>(),
           "controller"_a, "plant"_a, "tasks"_a, "trajectory"_a, "law"_a)
      .def("configure", &Engine::configure, "tasks"_a, "trajectory"_a, "law"_a)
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
              double dt, const std::vector<DisturbanceSpec>& disturbances) {
             e.check_state(q, nu);
             Engine::check_vector(tau, e.nu(), "tau");
             Vector q_next, nu_next;
             e.rk4_step(q, nu, tau, t, dt, disturbances, q_next, nu_next);
             return nb::make_tuple(q_next, nu_next);
           })
      .def(
          "run",
          [](Engine& e, const RunSpec& spec) {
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
            out.interrupt_type = interrupt_type;
            return out;
          },
          "spec"_a)
      .def(
          "run_with_law",
          [](Engine& e, const RunSpec& spec, nb::object law) {
            // The loop with a law written in Python (called once per period, the lock held
            // for the run); returns the record and the exception the law raised, or None.
            std::string interrupt_type;
            auto interrupted = [&interrupt_type](std::string& why) {
              nb::gil_scoped_acquire acquire;
              if (PyErr_CheckSignals() == 0) return false;
              nb::python_error error;
              interrupt_type = nb::cast<std::string>(error.type().attr("__name__"));
              why = nb::cast<std::string>(nb::str(error.value()));
              return true;
            };
            nb::object raised = nb::none();
            const PythonLaw call = python_law(std::move(law), raised, e.nu());
            // The lock is held for the whole run: the law takes it back at every period, and
            // the interpreter hands it to a waiting thread while the law's code runs.
            RunOutput out = e.run(spec, interrupted, &call);
            out.interrupt_type = interrupt_type;
            return nb::make_tuple(out, raised);
          },
          "spec"_a, "law"_a);

  // ------------------------------------------------------------------------- timings
  nb::module_ timings = m.def_submodule("bench", "Timings made and measured inside C++.");
  const auto released = nb::call_guard<nb::gil_scoped_release>();
  timings.def("time_step", &bench::time_step, "engine"_a, "Q"_a, "NU"_a, "rounds"_a, released)
      .def("time_step_floor", &bench::time_step_floor, "engine"_a, "Q"_a, "NU"_a, "rounds"_a,
           released)
      .def("time_forward_dynamics", &bench::time_forward_dynamics, "engine"_a, "Q"_a, "NU"_a,
           "TAU"_a, "rounds"_a, released)
      .def("time_forward_dynamics_floor", &bench::time_forward_dynamics_floor, "engine"_a,
           "Q"_a, "NU"_a, "rounds"_a, released)
      .def("time_rk4", &bench::time_rk4, "engine"_a, "Q"_a, "NU"_a, "TAU"_a, "rounds"_a,
           released)
      .def("time_rk4_floor", &bench::time_rk4_floor, "engine"_a, "Q"_a, "NU"_a, "rounds"_a,
           released)
      .def("time_run_floor", &bench::time_run_floor, "engine"_a, "Q"_a, "NU"_a, released);
}
