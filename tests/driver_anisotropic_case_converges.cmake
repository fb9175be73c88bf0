# The shipped anisotropic case (cases/case1_stress_ratio.toml, the default
# mesh) converges: no "still changing" warning, every layer's fixed point
# within the tolerance, and the weight balanced (issue 14).
file(REMOVE_RECURSE ${OUT})
file(MAKE_DIRECTORY ${OUT})
file(WRITE ${OUT}/case.toml "base = \"${SOURCE}/cases/case1_stress_ratio.toml\"\n[output]\nplots = false\n")
execute_process(COMMAND ${HOPPER} run ${OUT}/case.toml --out ${OUT}/run
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message("${out}${err}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "hopper run failed with exit code ${rc}")
endif()
if("${out}${err}" MATCHES "did not reach its tolerance")
  message(FATAL_ERROR "the fixed point of the material laws did not converge")
endif()
file(READ ${OUT}/run/summary.json summary)
string(JSON unconverged GET "${summary}" filling layers_not_converged)
string(JSON imbalance GET "${summary}" reactions vertical_imbalance)
if(NOT unconverged EQUAL 0)
  message(FATAL_ERROR "${unconverged} layers not converged")
endif()
if(NOT imbalance MATCHES "^[-+0-9.eE]+$" OR imbalance GREATER 1e-8)
  message(FATAL_ERROR "reactions do not balance the weight: ${imbalance}")
endif()
