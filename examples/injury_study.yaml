# What if the flexor lost 60 % of its strength, the elbow could not extend past 100 deg of flexion
# (a contracture: the limit spring moves), or the excitation reached the muscles 50 ms late?
# Run:  myodyn study examples/injury_study.yaml --out injury-study
name: injury_study
model: elbow
task:
  simulate:
    excitations:                       # or a CSV file: exc.csv (time, flexor, extensor)
      flexor: {step: {time: 0.1, before: 0.01, after: 0.5}}
      extensor: 0.01
    t_end: 1.0
    initial: {elbow_flexion: 30deg}
vary:
  scenarios:
    weak_flexor: {/forceset/flexor/max_isometric_force: {scale: 0.4}}
    contracture: "elbow_limit.upper_limit = 100 deg"
    delay: "excitation delay 0.05 s"
  grid:
    /forceset/flexor/max_isometric_force: {scale: [0.2, 0.4, 0.6, 0.8, 1.0]}
  sample:
    n: 30
    seed: 1
    params:
      /forceset/flexor/max_isometric_force: {scale: {uniform: [0.5, 1.0]}}
      flexor.tendon_slack_length: {scale: {normal: {mean: 1.0, sd: 0.02, bounds: [0.95, 1.05]}}}
outcomes: [peak_angle, final_angle, peak_tendon_force, {time_to_target: {angle: 90 deg}}]
