"""The model layer: parameters and presets, kinematics, the closed-form dynamics (one
source: :mod:`.closed_form`), the MJCF, the symbolic derivation, the cross-validation
against MuJoCo and the DC drives. Imports nothing of the layers above."""
