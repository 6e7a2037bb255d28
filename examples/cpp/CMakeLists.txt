# vddo's controller in a C++ program: reads a controller spec (JSON, written by
# vddo.load_controller(scenario).spec()) and a file of states, one tick per state.
#
#   cmake -S examples/cpp -B build $(python -m vddo.core.cmake_args) && cmake --build build
#   ./build/vddo_controller_example spec.json states.csv > torques.csv
#
# vddo_DIR and CMAKE_PREFIX_PATH (the pin wheel's cmeel prefix) come from the Python environment
# vddo is installed in, with its [cpp] extra (cmeel-eigen, cmeel-urdfdom-headers).
cmake_minimum_required(VERSION 3.16)
project(vddo_controller_example CXX)
set(CMAKE_BUILD_TYPE Release CACHE STRING "")
find_package(vddo REQUIRED CONFIG)
add_executable(vddo_controller_example main.cpp)
target_link_libraries(vddo_controller_example PRIVATE vddo::controller)
# the pin wheel's shared libraries where they are, at run time
set_target_properties(vddo_controller_example PROPERTIES BUILD_RPATH "${CMAKE_PREFIX_PATH}/lib")
