# ilckit._loop: the compiled 1 kHz closed loop (see src/ilckit/native.py), and
# ilckit._kernels: the learning kernels (see src/ilckit/kernels.py), standard C++ only.
#
# Built by scikit-build-core (pyproject.toml). MuJoCo's C API and libmujoco come
# from the `mujoco` wheel, Pinocchio from the `pin`/`libpinocchio` wheels
# (cmeel.prefix), Eigen from `cmeel-eigen`; all are build requirements, found in
# the build environment's site-packages. The extension is installed next to those
# wheels at run time and finds their libraries through an $ORIGIN-relative RPATH.
cmake_minimum_required(VERSION 3.18...3.31)
project(ilckit_loop LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# -O2, no -march: Eigen's alignment and vector width must match the prebuilt
# libpinocchio (built for baseline x86-64), and no FMA contraction so that the
# arithmetic is the same sequence of IEEE operations as the numpy reference loop.
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG")
add_compile_options(-ffp-contract=off -fno-fast-math)

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)

# Where the build requirements live (build isolation puts them in an overlay
# site-packages): the mujoco package directory and every cmeel.prefix on sys.path.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c [=[
import importlib.util, os, sys
spec = importlib.util.find_spec("mujoco")
print(list(spec.submodule_search_locations)[0] if spec else "")
print(";".join(os.path.join(p, "cmeel.prefix") for p in sys.path if os.path.isdir(os.path.join(p, "cmeel.prefix"))))
]=]
  OUTPUT_VARIABLE _ilc_paths OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
string(REPLACE "\n" ";" _ilc_paths "${_ilc_paths}")
list(GET _ilc_paths 0 MUJOCO_PACKAGE_DIR)
list(LENGTH _ilc_paths _ilc_len)
set(CMEEL_PREFIXES "")
if(_ilc_len GREATER 1)
  list(SUBLIST _ilc_paths 1 -1 CMEEL_PREFIXES)
endif()
message(STATUS "ilckit: mujoco package at '${MUJOCO_PACKAGE_DIR}', cmeel prefixes '${CMEEL_PREFIXES}'")

# --- MuJoCo: headers and the versioned shared library shipped in the wheel
file(GLOB MUJOCO_LIBRARY "${MUJOCO_PACKAGE_DIR}/libmujoco.so.*")
if(NOT MUJOCO_PACKAGE_DIR OR NOT EXISTS "${MUJOCO_PACKAGE_DIR}/include/mujoco/mujoco.h" OR NOT MUJOCO_LIBRARY)
  message(FATAL_ERROR "ilckit: MuJoCo headers or libmujoco.so.* not found in the mujoco wheel ('${MUJOCO_PACKAGE_DIR}'); "
                      "is mujoco in [build-system] requires?")
endif()
list(GET MUJOCO_LIBRARY 0 MUJOCO_LIBRARY)
add_library(ilc_mujoco SHARED IMPORTED)
set_target_properties(ilc_mujoco PROPERTIES IMPORTED_LOCATION "${MUJOCO_LIBRARY}"
                                            INTERFACE_INCLUDE_DIRECTORIES "${MUJOCO_PACKAGE_DIR}/include")

# --- Pinocchio (+ Eigen, Boost headers, urdfdom) from the cmeel wheels
list(PREPEND CMAKE_PREFIX_PATH ${CMEEL_PREFIXES})
find_package(Eigen3 3.4 REQUIRED CONFIG)
set(Boost_NO_WARN_NEW_VERSIONS ON)
find_package(pinocchio REQUIRED CONFIG)

# --- nanobind
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
find_package(nanobind CONFIG REQUIRED)

# The learning kernels: standard C++ only, their own extension, linked against nothing else,
# so that a law learning from a log never loads MuJoCo or Pinocchio. Without Eigen: -O3 (it
# unrolls their per-sample loops over 3-7 columns, 2.6x faster).
nanobind_add_module(_kernels NOMINSIZE src/ilckit/_native/kernels_module.cpp src/ilckit/_native/kernels.cpp)
set_source_files_properties(src/ilckit/_native/kernels.cpp PROPERTIES COMPILE_OPTIONS "-O3")

# The closed loop's numerical core: plain C++ (Pinocchio + MuJoCo), no Python. Separate files so
# the cores compile in parallel (the URDF parser headers are the heavy part).
add_library(ilc_core OBJECT src/ilckit/_native/model.cpp src/ilckit/_native/loop.cpp)
target_link_libraries(ilc_core PUBLIC pinocchio::pinocchio_default pinocchio::pinocchio_parsers ilc_mujoco)

nanobind_add_module(_loop NOMINSIZE src/ilckit/_native/module.cpp)
target_link_libraries(_loop PRIVATE ilc_core ilc_mujoco)
target_link_options(_loop PRIVATE "LINKER:--as-needed")

# Run time: the extension sits in site-packages/ilckit/, next to mujoco/ and
# cmeel.prefix/lib/ of the same environment.
set_target_properties(_loop PROPERTIES
  BUILD_WITH_INSTALL_RPATH ON
  INSTALL_RPATH "$ORIGIN/../mujoco;$ORIGIN/../cmeel.prefix/lib"
  SKIP_BUILD_RPATH OFF)

install(TARGETS _loop _kernels LIBRARY DESTINATION ilckit)
