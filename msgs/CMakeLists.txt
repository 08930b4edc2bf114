# pas_lcm message types: generated for C++, Python and Java by the lcm-gen of the lcm package
# (the PyPI wheel ships it). Generated code lives in the build tree only and is never committed:
#
#   <build>/msgs/cpp/pas_lcm/*.hpp      C++ headers        target pas_lcm_cpp (INTERFACE)
#   <build>/msgs/python/pas_lcm/*.py    Python package     target pas_lcm_python; installed into
#                                                          the wheel beside `pas` under SKBUILD
#   <build>/msgs/pas_lcm_types.jar      Java classes       target pas_lcm_java (for lcm-spy)
#
# The Python side finds its package through pas.lcm_msgs (import pas_lcm, then
# $PAS_LCMTYPES_PATH, then this build tree's python/ folder, then an on-demand lcm-gen run into a
# cache); see docs/deployment.md.

set(PAS_LCM_TYPES
  ${CMAKE_CURRENT_SOURCE_DIR}/observation_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/velocity_cmd_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/heartbeat_t.lcm
)

# ---- C++ ---------------------------------------------------------------------------------------
lcm_wrap_types(CPP_HEADERS pas_lcm_cpp_headers DESTINATION ${CMAKE_CURRENT_BINARY_DIR}/cpp
               ${PAS_LCM_TYPES})
lcm_add_library(pas_lcm_cpp CPP ${pas_lcm_cpp_headers})
target_include_directories(pas_lcm_cpp INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/cpp>)

# ---- Python ------------------------------------------------------------------------------------
lcm_wrap_types(PYTHON_SOURCES pas_lcm_python_sources DESTINATION ${CMAKE_CURRENT_BINARY_DIR}/python
               ${PAS_LCM_TYPES})
add_custom_target(pas_lcm_python ALL DEPENDS ${pas_lcm_python_sources})
set(PAS_LCM_PYTHON_DIR ${CMAKE_CURRENT_BINARY_DIR}/python CACHE INTERNAL "generated pas_lcm Python")
if(SKBUILD)
  install(DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/python/pas_lcm DESTINATION .
          FILES_MATCHING PATTERN "*.py")
endif()

# ---- Java (lcm-spy) ----------------------------------------------------------------------------
find_package(Java 1.8 COMPONENTS Development QUIET)
if(Java_FOUND AND TARGET lcm-java)
  include(UseJava)
  lcm_wrap_types(JAVA_SOURCES pas_lcm_java_sources DESTINATION ${CMAKE_CURRENT_BINARY_DIR}/java
                 ${PAS_LCM_TYPES})
  get_target_property(_pas_lcm_jar lcm-java JAR_FILE)
  add_jar(pas_lcm_java SOURCES ${pas_lcm_java_sources} INCLUDE_JARS ${_pas_lcm_jar}
          OUTPUT_NAME pas_lcm_types)
  message(STATUS "pas: lcm-spy types jar ${CMAKE_CURRENT_BINARY_DIR}/pas_lcm_types.jar")
else()
  message(STATUS "pas: no javac or lcm.jar, the lcm-spy types jar is not built")
endif()
