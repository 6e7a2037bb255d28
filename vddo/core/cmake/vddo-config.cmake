# find_package(vddo CONFIG) with vddo_DIR = <site-packages>/vddo/core/cmake (print it with
# `python -m vddo.core.cmake_args`): the target vddo::controller, vddo's controller for a C++ loop
# (include/vddo/controller.hpp), a static library compiled from the installed sources against the
# pin wheel's Pinocchio (CMAKE_PREFIX_PATH = <site-packages>/cmeel.prefix, which also holds
# cmeel-eigen's Eigen, cmeel-urdfdom-headers' headers and Boost.JSON: `pip install vddo[cpp]`).
get_filename_component(_vddo_core "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)
find_package(pinocchio REQUIRED CONFIG)
# the wheel ships release builds only (its variant check would otherwise want a debug runtime)
set(Boost_USE_DEBUG_RUNTIME OFF)
find_package(Boost REQUIRED CONFIG COMPONENTS json)
if(NOT TARGET vddo::controller)
  add_library(vddo_controller STATIC "${_vddo_core}/lib/controller.cpp")
  add_library(vddo::controller ALIAS vddo_controller)
  target_include_directories(vddo_controller PUBLIC "${_vddo_core}/include")
  target_compile_features(vddo_controller PUBLIC cxx_std_17)
  # as setup.py compiles the core: Eigen's assertions off, no fused multiply-add (the same
  # numbers as the Python module's core)
  target_compile_definitions(vddo_controller PRIVATE NDEBUG)
  target_compile_options(vddo_controller PRIVATE -O2 -ffp-contract=off)
  set_target_properties(vddo_controller PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_link_libraries(vddo_controller PUBLIC pinocchio::pinocchio_parsers
                                               pinocchio::pinocchio_default Boost::json)
endif()
set(vddo_FOUND TRUE)
