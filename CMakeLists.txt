cmake_minimum_required(VERSION 3.18)
project(pas VERSION 0.1.0 LANGUAGES CXX)

# The core is exact-arithmetic sensitive: ORCA must reproduce RVO2's float32 trajectories bit for
# bit, which needs no FMA contraction and no fast-math anywhere in the core.
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PAS_BUILD_TESTS "Build the GoogleTest suite of the core" ON)
option(PAS_BUILD_PYTHON "Build the pybind11 module pas._core" ON)
option(PAS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

set(PAS_CORE_FLAGS -ffp-contract=off -fno-fast-math -Wall -Wextra)
if(PAS_SANITIZE)
  list(APPEND PAS_CORE_FLAGS -fsanitize=address,undefined,float-divide-by-zero -fno-omit-frame-pointer
       -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined,float-divide-by-zero)
endif()

# ---- the core: Eigen and the standard library only -------------------------------------------
add_library(pas_core STATIC
  cpp/src/orca.cc
  cpp/src/rng.cc
  cpp/src/laser.cc
  cpp/src/grid.cc
  cpp/src/detector.cc
  cpp/src/walls.cc
  cpp/src/layout.cc
  cpp/src/robot_orca.cc
  cpp/src/tracker.cc
  cpp/src/crowd.cc
  cpp/src/crowd_walls.cc
  cpp/src/batch_env.cc
  cpp/src/bench.cc
)
target_include_directories(pas_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>)
target_link_libraries(pas_core PUBLIC Eigen3::Eigen Threads::Threads)
target_compile_options(pas_core PRIVATE ${PAS_CORE_FLAGS})
# The laser's and the grids' per-beam loops vectorise only when floating-point operations may be
# executed speculatively; this changes no result (no reassociation, no contraction), and the
# ORCA solver keeps the default.
set_source_files_properties(cpp/src/laser.cc cpp/src/grid.cc PROPERTIES
                            COMPILE_OPTIONS -fno-trapping-math)

# ---- Python module ----------------------------------------------------------------------------
if(PAS_BUILD_PYTHON)
  find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
  # pybind11 from pip installs its CMake package inside site-packages: ask it where.
  if(NOT pybind11_DIR)
    execute_process(COMMAND ${Python_EXECUTABLE} -m pybind11 --cmakedir
                    OUTPUT_VARIABLE _pas_pybind11_dir OUTPUT_STRIP_TRAILING_WHITESPACE
                    RESULT_VARIABLE _pas_pybind11_rc ERROR_QUIET)
    if(_pas_pybind11_rc EQUAL 0)
      set(pybind11_DIR ${_pas_pybind11_dir})
    endif()
  endif()
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core MODULE
    cpp/bindings/module.cc
    cpp/bindings/bind_orca.cc
    cpp/bindings/bind_env.cc
  )
  target_link_libraries(_core PRIVATE pas_core)
  target_compile_options(_core PRIVATE ${PAS_CORE_FLAGS})
  if(SKBUILD)
    install(TARGETS _core LIBRARY DESTINATION pas)
  else()
    # A plain CMake build drops the module next to the sources so that PYTHONPATH=python works;
    # PAS_PYTHON_OUTPUT_DIR moves it (scripts/sanitize.sh builds an ASan module into its own tree).
    set(PAS_PYTHON_OUTPUT_DIR ${CMAKE_CURRENT_SOURCE_DIR}/python/pas CACHE PATH
        "Folder the non-SKBUILD build writes the _core module into")
    set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PAS_PYTHON_OUTPUT_DIR})
  endif()
endif()

# ---- the package's data: presets, message definitions, launch files, shipped policies ---------
# pas.resources finds them in pas/share: the wheel installs copies there; a plain CMake build
# links the clone's folders into python/pas/share, so that PYTHONPATH=python works the same way.
set(PAS_SHIPPED_POLICIES pas_vae pas_vae_quick pas_vae_turtlebot pas_vae_robust)
if(SKBUILD)
  install(DIRECTORY configs/ DESTINATION pas/share/configs FILES_MATCHING PATTERN "*.yaml")
  install(DIRECTORY msgs/ DESTINATION pas/share/msgs FILES_MATCHING PATTERN "*.lcm")
  install(DIRECTORY launch/ DESTINATION pas/share/launch)
  foreach(policy ${PAS_SHIPPED_POLICIES})
    # What loading, evaluating, rendering and exporting the policy read; not its pictures.
    install(DIRECTORY docs/results/${policy}/ DESTINATION pas/share/docs/results/${policy}
            FILES_MATCHING PATTERN "*.pt" PATTERN "*.yaml" PATTERN "*.json" PATTERN "*.ts"
            PATTERN "*.sha256" PATTERN "README.md" PATTERN "episode" EXCLUDE
            PATTERN "other_seeds" EXCLUDE PATTERN "seed_*" EXCLUDE
            PATTERN "trial_*" EXCLUDE)
  endforeach()
elseif(PAS_BUILD_PYTHON)
  set(_pas_share ${CMAKE_CURRENT_SOURCE_DIR}/python/pas/share)
  file(MAKE_DIRECTORY ${_pas_share}/docs/results)
  foreach(item configs msgs launch)  # relative links: the clone may move
    file(CREATE_LINK ../../../${item} ${_pas_share}/${item} SYMBOLIC)
  endforeach()
  foreach(policy ${PAS_SHIPPED_POLICIES})
    file(CREATE_LINK ../../../../../docs/results/${policy} ${_pas_share}/docs/results/${policy}
         SYMBOLIC)
  endforeach()
endif()

# ---- C++ tests --------------------------------------------------------------------------------
if(PAS_BUILD_TESTS AND NOT SKBUILD)
  find_package(GTest REQUIRED)
  enable_testing()
  add_executable(pas_core_tests
    cpp/tests/orca_golden_test.cc
    cpp/tests/orca_validation_test.cc
    cpp/tests/laser_test.cc
    cpp/tests/grid_test.cc
    cpp/tests/crowd_test.cc
    cpp/tests/detector_test.cc
    cpp/tests/randomize_test.cc
    cpp/tests/reward_test.cc
    cpp/tests/walls_test.cc
    cpp/tests/layout_mix_test.cc
    cpp/tests/robot_orca_test.cc
    cpp/tests/tracker_test.cc
  )
  target_link_libraries(pas_core_tests PRIVATE pas_core GTest::gtest GTest::gtest_main)
  target_compile_options(pas_core_tests PRIVATE ${PAS_CORE_FLAGS})
  target_compile_definitions(pas_core_tests PRIVATE
    PAS_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/tests/data")
  include(GoogleTest)
  gtest_discover_tests(pas_core_tests DISCOVERY_TIMEOUT 60)
endif()

# ---- deployment: LCM messages, the ROS 1 driver and the fake robot (optional) -----------------
# Built when their dependencies are found; nothing above depends on them. The lcm CMake package
# is looked up normally and then in the site-packages of the Python that has the lcm wheel.
option(PAS_BUILD_LCM "Generate the pas_lcm LCM types (C++, Python, Java) when lcm is found" ON)
option(PAS_BUILD_ROS "Build the ROS 1 driver and fake robot when roscpp is found" ON)
if(PAS_BUILD_LCM)
  find_package(lcm CONFIG QUIET)
  if(NOT lcm_FOUND)
    find_package(Python 3.9 COMPONENTS Interpreter QUIET)
    if(Python_Interpreter_FOUND)
      execute_process(
        COMMAND ${Python_EXECUTABLE} -c "import os, lcm; print(os.path.dirname(os.path.dirname(lcm.__file__)))"
        OUTPUT_VARIABLE _pas_lcm_prefix OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
      if(_pas_lcm_prefix)
        find_package(lcm CONFIG QUIET HINTS ${_pas_lcm_prefix} NO_DEFAULT_PATH)
      endif()
    endif()
  endif()
  if(lcm_FOUND)
    include(${LCM_USE_FILE})
    add_subdirectory(msgs)
    if(PAS_BUILD_ROS AND NOT SKBUILD)
      add_subdirectory(cpp/ros)
      # The launch files inside package pas_ros: `roslaunch pas_ros sim.launch` from any folder.
      if(TARGET pas_driver)
        file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR}/launch ${CMAKE_BINARY_DIR}/ros/pas_ros/launch
             SYMBOLIC)
      endif()
    endif()
  else()
    message(STATUS "pas: lcm not found, skipping msgs/ and the ROS driver")
  endif()
endif()
