# ringgyro_mc example (README "ringgyro_mc"): 200 triads as manufactured, each ring with its own Q,
# the triad one frequency split, over 20 s of a 1 Hz sine about z.
#   ringgyro_mc run config/mc/example.yaml --out mc_example
params_file: ../ringgyro.yaml              # relative paths start from this file's folder
params: {fidelity: envelope}
realisations: 200
seed: 1
draws:
  ring.damping_ratio: {normal: {mean: 1.0e-4, sd: 1.0e-5, truncate_sigma: 3}, per_axis: true}
  imperfection.frequency_split_hz: {uniform: [0.0, 0.5]}
workload:
  profile: sine:0.5:1.0
  duration_s: 20
