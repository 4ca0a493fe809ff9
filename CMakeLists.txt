# The native core of wmm (src/native): a nanobind extension, wmm._native, linked against the
# explicit template instantiations of the pin wheel's libpinocchio.
cmake_minimum_required(VERSION 3.18)
project(wmm_native LANGUAGES CXX)

option(WMM_NATIVE "Build the native core (off: the Python path serves everything)" ON)
# The paper's robot goes into the wheel beside the package, native core or not.
install(FILES urdf/wmm.urdf DESTINATION wmm/urdf)
if(NOT WMM_NATIVE)
  message(STATUS "wmm: the native core is off (WMM_NATIVE=OFF); the Python path serves all")
  return()
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
# The headers and CMake configs of libpinocchio and its dependencies are in the cmeel
# prefix of the environment (the build environment's, with libpinocchio[build]).
execute_process(COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
                OUTPUT_VARIABLE WMM_CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
                COMMAND_ERROR_IS_FATAL ANY)
list(APPEND CMAKE_PREFIX_PATH "${WMM_CMEEL_PREFIX}")
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE
                COMMAND_ERROR_IS_FATAL ANY)
find_package(nanobind CONFIG REQUIRED)
find_package(pinocchio REQUIRED)

# The core's files mirror the Python modules; the bindings (module.cpp) include none of
# Pinocchio. The core's files compile as one unit (a unity build, the default): each would
# otherwise parse Pinocchio's headers again, about 10 s apiece. WMM_NATIVE_UNITY=OFF
# compiles them one by one (to check that each stands alone).
set(WMM_NATIVE_CORE
    src/native/linalg.cpp src/native/robot.cpp src/native/trajectories.cpp
    src/native/tasks.cpp src/native/laws.cpp src/native/qp.cpp src/native/plant.cpp src/native/engine.cpp
    src/native/bench.cpp)
option(WMM_NATIVE_UNITY "Compile the native core's files as one unit" ON)

# NOMINSIZE: nanobind builds for size (-Os) by default, 4 x slower here. No -march=native:
# Eigen's alignment must match the wheel's.
nanobind_add_module(_native NOMINSIZE ${WMM_NATIVE_CORE} src/native/mujoco_plant.cpp
                    src/native/module.cpp)
# The qp law's fallback solver is ProxQP's dense solver, header-only, from the proxsuite wheel
# in the cmeel prefix (pyproject's build requirements bring it); without its headers the
# law answers from its own active-set method alone (src/native/qp.hpp).
find_path(WMM_PROXSUITE_INCLUDE proxsuite/proxqp/dense/dense.hpp
          PATHS "${WMM_CMEEL_PREFIX}/include" NO_DEFAULT_PATH)
if(WMM_PROXSUITE_INCLUDE)
  message(STATUS "wmm: the native qp law falls back on ProxQP (${WMM_PROXSUITE_INCLUDE})")
  target_compile_definitions(_native PRIVATE WMM_PROXQP)
  target_include_directories(_native PRIVATE "${WMM_PROXSUITE_INCLUDE}")
else()
  message(STATUS "wmm: no ProxQP headers: the native qp law uses its active-set method alone")
endif()
# The MuJoCo plant compiles against MuJoCo's headers where the build environment has the
# mujoco wheel (pyproject's build requirements bring it); it calls the library the Python
# module loads, found at run time (no link to one MuJoCo version). Without the headers the
# core steps the model plant only.
execute_process(COMMAND "${Python_EXECUTABLE}" -c
                "import mujoco, os; print(os.path.join(os.path.dirname(mujoco.__file__), 'include'))"
                OUTPUT_VARIABLE WMM_MUJOCO_INCLUDE OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE WMM_MUJOCO_FOUND ERROR_QUIET)
if(WMM_MUJOCO_FOUND EQUAL 0 AND EXISTS "${WMM_MUJOCO_INCLUDE}/mujoco/mujoco.h")
  message(STATUS "wmm: the native core steps MuJoCo (headers in ${WMM_MUJOCO_INCLUDE})")
  set_source_files_properties(src/native/mujoco_plant.cpp PROPERTIES
    COMPILE_DEFINITIONS WMM_MUJOCO INCLUDE_DIRECTORIES "${WMM_MUJOCO_INCLUDE}")
  target_link_libraries(_native PRIVATE ${CMAKE_DL_LIBS})
else()
  message(STATUS "wmm: no MuJoCo headers; the native core steps the model plant only")
endif()
if(WMM_NATIVE_UNITY)
  set_source_files_properties(${WMM_NATIVE_CORE} PROPERTIES UNITY_GROUP core)
  set_target_properties(_native PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
endif()
target_link_libraries(_native PRIVATE pinocchio::pinocchio_default)
# At run time the extension finds libpinocchio in site-packages/cmeel.prefix/lib (wmm/ is
# beside cmeel.prefix/ in site-packages).
set_target_properties(_native PROPERTIES
  INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib;$ORIGIN/../cmeel.prefix/lib64"
  BUILD_WITH_INSTALL_RPATH ON)
install(TARGETS _native LIBRARY DESTINATION wmm)
