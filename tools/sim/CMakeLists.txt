# tools/mrobs sim (tools/sim/mrobs_sim.py) runs host_sim/mrobs-sim; its tests are pytest suites
# against independent references (scipy Radau, closed forms, ISO 8608, statistics).
if(MROBS_HOST AND MROBS_SYSTEM_TESTS AND TARGET mrobs-sim)
  set(_t ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  mrobs_add_pytest(NAME host_sim.reference_radau PATH ${_t}/test_reference.py LABELS host_sim TIMEOUT 300)
  mrobs_add_pytest(NAME host_sim.linear_limit PATH ${_t}/test_linear_limit.py LABELS host_sim TIMEOUT 120)
  mrobs_add_pytest(NAME host_sim.iso8608_psd PATH ${_t}/test_iso8608.py LABELS host_sim TIMEOUT 120)
  mrobs_add_pytest(NAME host_sim.sensors PATH ${_t}/test_sensors.py LABELS host_sim TIMEOUT 120)
  mrobs_add_pytest(NAME host_sim.cli PATH ${_t}/test_cli.py LABELS host_sim TIMEOUT 120)
  if(TARGET mrobs_telemetry_lcm)
    mrobs_add_pytest(NAME host_sim.lcm_log PATH ${_t}/test_lcm_log.py LABELS host_sim lcm TIMEOUT 60)
  endif()
endif()
