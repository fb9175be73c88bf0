# `hopper chart` end to end: a grid of two outlet widths at one half angle
# on either side of the critical width, on 1 and on 2 ranks. Checks that the
# points are shared out and gathered right (the same F on 1 and 2 ranks,
# each point's run where the chart says), that the verdict agrees with F,
# and that the confirmation at the interpolated width lands near F = 1.
set(CASE ${SOURCE}/tests/cases/chart_shallow.toml)
file(REMOVE_RECURSE ${OUT})
file(MAKE_DIRECTORY ${OUT})

function(chart dir)
  execute_process(COMMAND ${ARGN} ${HOPPER} chart ${CASE} --out ${OUT}/${dir}
                          --widths 0.08,0.16 --half-angles 30
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "hopper chart (${dir}): exit ${rc}: ${out}${err}")
  endif()
  message(STATUS "${out}")
endfunction()
chart(serial)
chart(two_ranks ${MPIEXEC} --allow-run-as-root -n 2)

foreach(dir serial two_ranks)
  foreach(f chart.json chart.csv)
    if(NOT EXISTS ${OUT}/${dir}/${f})
      message(FATAL_ERROR "${dir}: no ${f}")
    endif()
  endforeach()
  file(READ ${OUT}/${dir}/chart.json json_${dir})
endforeach()

string(JSON n LENGTH "${json_serial}" points)
string(JSON n2 LENGTH "${json_two_ranks}" points)
string(JSON ranks GET "${json_two_ranks}" mpi_ranks)
if(NOT n EQUAL 3 OR NOT n2 EQUAL 3 OR NOT ranks EQUAL 2)
  message(FATAL_ERROR "expected 2 grid points and 1 confirmation on 1 and 2 ranks: "
                      "${n} and ${n2} points, ${ranks} ranks")
endif()
math(EXPR last "${n} - 1")
foreach(i RANGE ${last})
  foreach(key outlet_width half_angle_deg factor_of_safety outcome confirmation)
    string(JSON a GET "${json_serial}" points ${i} ${key})
    string(JSON b GET "${json_two_ranks}" points ${i} ${key})
    if(NOT a STREQUAL b)
      message(FATAL_ERROR "point ${i}: ${key} is ${a} on 1 rank, ${b} on 2")
    endif()
  endforeach()
  string(JSON F GET "${json_serial}" points ${i} factor_of_safety)
  string(JSON outcome GET "${json_serial}" points ${i} outcome)
  string(JSON B GET "${json_serial}" points ${i} outlet_width)
  string(JSON results GET "${json_serial}" points ${i} results)
  if(NOT EXISTS ${OUT}/serial/${results}/summary.json)
    message(FATAL_ERROR "point ${i} (B ${B}): its run is not at ${results} (in the chart)")
  endif()
  # The point's own run has the chart's F (its first round's) and rounds.
  file(READ ${OUT}/serial/${results}/summary.json summary)
  string(JSON runF GET "${summary}" opening collapse first_round factor_of_safety)
  string(JSON rounds GET "${json_serial}" points ${i} rounds)
  string(JSON runRounds GET "${summary}" opening collapse rounds analysed)
  if(NOT runF STREQUAL F OR NOT runRounds EQUAL rounds)
    message(FATAL_ERROR "point ${i}: the chart says F = ${F} in ${rounds} rounds, its run "
                        "${runF} in ${runRounds}")
  endif()
  # Its bracket (which the plot reads at the margin) holds F: equilibrium at
  # its lower end, F the midpoint.
  string(JSON bound GET "${json_serial}" points ${i} factor_of_safety_is_lower_bound)
  if(NOT bound)
    string(JSON lo GET "${json_serial}" points ${i} factor_of_safety_bracket 0)
    string(JSON hi GET "${json_serial}" points ${i} factor_of_safety_bracket 1)
    if(lo GREATER F OR hi LESS F OR NOT lo LESS hi)
      message(FATAL_ERROR "point ${i}: F = ${F} outside its bracket [${lo}, ${hi}]")
    endif()
  endif()
  # It records the Newton cap and retry that bound its F (cases/case1_collapse.toml's).
  string(JSON cap GET "${summary}" opening collapse newton_max_iterations)
  string(JSON retried GET "${summary}" opening collapse stalled_steps_retried)
  if(NOT cap EQUAL 150 OR NOT retried STREQUAL "OFF")
    message(FATAL_ERROR "point ${i}: Newton's cap ${cap} and retry ${retried} recorded, "
                        "the case asks for 150 and no retry")
  endif()
  # F >= 1: it stands at once; F < 1: the first dome collapses, and only
  # a later round can stand.
  if(F GREATER_EQUAL 1 AND (NOT outcome STREQUAL "arching" OR NOT rounds EQUAL 1))
    message(FATAL_ERROR "point ${i} (B ${B}): F = ${F} >= 1 but ${outcome} in ${rounds} rounds")
  endif()
  if(F LESS 1 AND rounds EQUAL 1 AND outcome STREQUAL "arching")
    message(FATAL_ERROR "point ${i} (B ${B}): F = ${F} < 1 but the verdict is arching")
  endif()
  message(STATUS "point ${i}: B ${B} m, F ${F}, ${outcome}")
endforeach()

# The grid brackets F = 1 (measured 1.24 at 80 mm, 0.86 at 160 mm), and the
# confirmation at the interpolated width is close to it (0.998 measured).
string(JSON F0 GET "${json_serial}" points 0 factor_of_safety)
string(JSON F1 GET "${json_serial}" points 1 factor_of_safety)
string(JSON Fc GET "${json_serial}" points 2 factor_of_safety)
string(JSON Bc GET "${json_serial}" critical_width 0 crossings 0 critical_width)
if(NOT (F0 GREATER 1 AND F1 LESS 1))
  message(FATAL_ERROR "the grid does not bracket F = 1: F ${F0}, ${F1}")
endif()
if(Fc LESS 0.95 OR Fc GREATER 1.05)
  message(FATAL_ERROR "the confirmation at the interpolated width has F = ${Fc}, not within 5 % of 1")
endif()
if(Bc LESS 0.08 OR Bc GREATER 0.16)
  message(FATAL_ERROR "the critical width ${Bc} m is outside the grid's bracket")
endif()
message(STATUS "critical width ${Bc} m; confirmation F = ${Fc}")
