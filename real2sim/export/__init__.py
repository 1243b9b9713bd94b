"""Export a written scene folder to other simulators: URDF, SDF (Gazebo), USD (Isaac Sim)."""
