"""mt3.sim: the MuJoCo tabletop world (Sawyer + Robotiq 2F-85, head RGB-D camera), procedural objects,
micro skills with scripted demonstrators and success checks, and the gymnasium env.

Rendering is headless by default: `import mt3` sets MUJOCO_GL=egl unless the environment already chose
a backend (it must happen before mujoco is imported).
"""
