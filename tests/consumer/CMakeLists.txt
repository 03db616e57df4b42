# A project outside pixood's tree that uses the installed pixood: find_package(pixood CONFIG), link
# pixood::pixood, include only <pixood/...>. Built and run by tests/consumer/consumer_test.sh.
cmake_minimum_required(VERSION 3.25)
project(pixood_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(pixood 0.1 CONFIG REQUIRED)
add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE pixood::pixood)
