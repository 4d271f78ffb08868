# ringgyro_mc example (README "A five-minute tour"): 100 triads as manufactured, each ring with its own Q,
# the triad one frequency split and one damping split, both at 22.5 deg from the drive axis (where an n = 2
# split couples the modes most: sin 2n*theta = 1), over 10 s of a slow sine about z.
#   scripts/env ringgyro_mc run config/mc/example.yaml --out "$(mktemp -d)/mc"
params_file: ../ringgyro.yaml              # relative paths start from this file's folder
params: {fidelity: envelope, imperfection.stiffness_axis_deg: 22.5, imperfection.damping_axis_deg: 22.5}
realisations: 100
seed: 1
draws:
  ring.damping_ratio: {normal: {mean: 1.0e-4, sd: 1.0e-5, truncate_sigma: 3}, per_axis: true}
  imperfection.frequency_split_hz: {uniform: [0.0, 0.05]}
  imperfection.damping_split_per_s: {uniform: [0.0, 0.01]}
workload:
  profile: sine:0.5:0.1
  duration_s: 10
