# A simulated Franka Panda (PyBullet, headless) carries the accepted plan out; the state is read back
# from the physics and compared with the planned one. Use: ip-run runtime=pybullet
# Domains: blocksworld, ballmoving, cooking (see docs/robot.md for what each scene abstracts).
name: pybullet
_target_: ip_runtime.runtime.pybullet_runtime.PyBulletRuntime
grasp_fault_rate: 0.0    # probability that a grasp slips and the object is dropped during the lift
frames: true             # with execute=true: one PNG per executed step (and one of the laid-out scene) into
                         # <run_dir>/frames/<problem>/, referenced by the episode record and shown by the viewer
snapshot_dir: null       # another folder for the frames (outside the run: the record keeps absolute paths)
snapshot_size: [160, 120]  # frame width and height (about 20 kB a PNG at this size; 320x240: 69 kB)
gui: false               # true opens the PyBullet GUI (needs a display)
time_step: 0.004166666666666667  # 1/240 s
speed: 0.5               # end-effector speed along straight moves, m/s
tolerance: 0.01          # perception: height tolerance for "resting on", m
align_tolerance: 0.015   # perception: centre alignment for (on x y), m
