# The MuJoCo truck, its HISLO load and the hydro-pneumatic struts: the defaults of
# hislo.sims.truck.config.TruckConfig, with where each value comes from. Every key is validated;
# unknown keys fail. SI units throughout (kg, m, N, s, rad). Derivations: docs/truck.md.
# The struts' condition is not here (k and c, or nitrogen, oil and orifice): it comes per run
# (from the ageing process, a PI, or a file). A strut model's parameters are its own section,
# named as the model's params_section (hydropneumatic: sims/struts/hydropneumatic.py).

strut_model: hydropneumatic  # hydropneumatic (physical states) | linear (the source's k, c)

geometry:                    # class values for a CAT 793D (spec-sheet scale), assumptions
  sprung_mass_kg: 125000.0   # frame + bed + engine: 165 t empty less wheels, cab, final drives
  sprung_inertia_kg_m2: [400000.0, 1600000.0, 1700000.0]   # roll, pitch, yaw of a 12x7.6x4 m box
  cg_height_m: 2.5
  x_front_m: 3.2             # front axle ahead of the sprung CG; 5.9 m wheelbase with x_rear
  x_rear_m: 2.7
  y_front_m: 2.6             # half tracks
  y_rear_m: 2.3
  unsprung_front_kg: 5000.0  # one 40.00R57 wheel and tyre
  unsprung_rear_kg: 8000.0   # half the rear axle with a dual pair
  tyre_radius_m: 1.8

tyres:                       # vertical, per corner (class values for giant radials)
  k_front_n_per_m: 4500000.0
  k_rear_n_per_m: 9000000.0  # dual pair
  c_front_n_s_per_m: 40000.0
  c_rear_n_s_per_m: 80000.0

cab:
  mass_kg: 4000.0
  position_m: [4.2, 2.0, 1.2]   # mount centre from the sprung CG: deck, left, over the front axle
  k_heave_n_per_m: 4000000.0
  c_heave_n_s_per_m: 60000.0
  k_pitch_n_m_per_rad: 6900000.0   # calibrated (new truck fore-aft RMS 0.304 m/s^2)
  c_pitch_n_m_s_per_rad: 80400.0   # calibrated
  k_roll_n_m_per_rad: 1500000.0
  c_roll_n_m_s_per_rad: 20000.0
  seat_height_m: 0.9
  seat_mass_kg: 130.0               # seat top + seated operator
  k_seat_n_per_m: 12270.0           # calibrated: 1.55 Hz with the operator
  c_seat_n_s_per_m: 464.0           # calibrated: damping ratio 0.06 (real seats 0.2-0.4)

load:                        # one HISLO event: the source's "three-step" force of a 100 t pass
  pass_mass_kg: 100000.0     # the source's pass
  drop_height_m: 3.0         # dipper to bed (assumption)
  dump_duration_s: 0.583     # calibrated (the source gives none): new truck 3.29 m/s^2 RMS
  step_s: 0.05               # smoothing of each step (ADAMS cubic STEP)
  n_passes: 2                # the source simulated two passes
  pass_spacing_s: 30.0       # a rope shovel's swing cycle (assumption)
  landing_x_m: -0.403        # calibrated: 0.4 m behind the sprung CG, inside the bed
  landing_y_m: 0.0
  initial_payload_kg: 0.0    # empty truck at the first pass
  window_s: 10.0             # metric window after the first pass (the source: 10 s)

hydropneumatic:              # sized at the empty truck's static loads (assumptions, class values)
  polytropic_index: 1.3      # between isothermal 1 and adiabatic nitrogen 1.4
  piston_area_front_m2: 0.0314   # 200 mm bore
  piston_area_rear_m2: 0.0491    # 250 mm bore
  stroke_m: 0.32
  design_stroke_m: 0.1       # stroke of a new strut under the empty truck
  design_gas_column_m: 0.12  # gas volume / area there; Table 6.1's k would need 3 cm (n F / k)
  fit_half_window_m: 0.03    # stroke window of the cubic fit to the gas law
  gas_temperature_k: 313.15  # this run's gas temperature (warmer is softer)
  design_temperature_k: 313.15
  oil_density_kg_m3: 870.0   # ISO VG 46 (for the implied orifice geometry)
  oil_viscosity_m2_s: 4.6e-05
  laminar_share: 0.3         # of Table 6.1's c at the reference velocity, from the laminar throttle
  reference_velocity_m_s: 0.1   # energy-equivalent strut velocity of the new-truck event
  discharge_coefficient: 0.7
  bump_stop_n_per_m: 50000000.0  # elastomer end stops
  bump_stop_n_s_per_m: 200000.0
