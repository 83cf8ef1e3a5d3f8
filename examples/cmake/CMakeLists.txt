# Builds the C and C++ examples against an installed hd2 (scripts/install-c PREFIX):
#   cmake -S examples/cmake -B build -DCMAKE_PREFIX_PATH=PREFIX && cmake --build build
cmake_minimum_required(VERSION 3.16)
project(hd2_examples C CXX)
find_package(hd2 0.1 REQUIRED)

add_executable(servo_loop ../c/servo_loop.c)
target_link_libraries(servo_loop PRIVATE hd2::hd2 m)

add_executable(servo_loop_static ../c/servo_loop.c)
target_link_libraries(servo_loop_static PRIVATE hd2::hd2_static m)

add_executable(chai3d_device ../cpp/chai3d_device.cpp)
target_compile_features(chai3d_device PRIVATE cxx_std_17)
target_link_libraries(chai3d_device PRIVATE hd2::hd2)
