# 10,000 one-second elbow simulations with sampled muscle parameters (issue 14, item 4).
# Run:  myodyn study benchmarks/studies/elbow_10000.yaml --out /tmp/elbow-10000
name: elbow_10000
model: elbow
task:
  simulate:
    excitations:
      flexor: {step: {time: 0.1, before: 0.01, after: 0.5}}
      extensor: 0.01
    t_end: 1.0
    initial: {elbow_flexion: 30deg}
    output_dt: 0.01
vary:
  sample:
    n: 10000
    seed: 1
    params:
      /forceset/flexor/max_isometric_force: {scale: {uniform: [0.5, 1.0]}}
      /forceset/flexor/optimal_fiber_length: {scale: {uniform: [0.9, 1.1]}}
      /forceset/flexor/tendon_slack_length: {scale: {uniform: [0.95, 1.05]}}
      /forceset/extensor/max_isometric_force: {scale: {normal: {mean: 1, sd: 0.1, bounds: [0.7, 1.3]}}}
outcomes: [peak_angle, final_angle, peak_tendon_force]
