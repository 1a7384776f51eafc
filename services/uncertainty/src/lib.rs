//! Pose uncertainty over rotor angles: U(theta_s) = tr(Lambda^-1) from the panorama.
