# gr_sim_node in the demo (make demo, tools/scenario.py stiffness_drift): sanches2013, all four lag
# stiffnesses drift +0.15 %/s from t = 5 s (true ground-resonance onset near +8.3 %, t ~ 61 s); 70 s of
# sim time at 2x real time, publishing /clock, starting once the monitor subscribes (1: what
# `ros2 launch gr_monitor grstab.launch.py sim_params_file:=.../sim_demo.yaml` starts; with record:=true
# add wait_for_subscribers:=2 so the bag starts at the first sample, as make demo does for its recorder).
/**:
  ros__parameters:
    preset: sanches2013
    stiffness_aging:
    - drift:start=5,rate=0.0015
    - drift:start=5,rate=0.0015
    - drift:start=5,rate=0.0015
    - drift:start=5,rate=0.0015
    real_time: false
    time_scale: 2.0
    duration_s: 70.0
    seed: 1
    wait_for_subscribers: 1
