# cep::analysis — reports about recordings and models, not the per-frame pipeline: the SPEC §7
# metrics (evaluation), statistics of recordings (residuals, rise times, forces) and the
# single-threshold separability of contact classes. Pure computation on top of cep::core.
add_library(cep_analysis STATIC
  src/evaluation.cpp
  src/recording_stats.cpp
  src/separability.cpp
)
add_library(cep::analysis ALIAS cep_analysis)
target_include_directories(cep_analysis PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cep_analysis PUBLIC cep::core PRIVATE cep::build_flags)
set_target_properties(cep_analysis PROPERTIES POSITION_INDEPENDENT_CODE ON)
