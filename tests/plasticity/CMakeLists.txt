# Unit tests of the return mapping: no DOLFINx, their own executable.
find_package(GTest REQUIRED)
include(GoogleTest)
add_executable(plasticity_tests test_mohr_coulomb.cpp test_second_order_cone.cpp)
target_link_libraries(plasticity_tests PRIVATE hopper_plasticity GTest::gtest GTest::gtest_main)
gtest_discover_tests(plasticity_tests)
