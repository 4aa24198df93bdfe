"""Control laws, pure functions of state and reference: computed torque (paper eq. 18–27), LQR,
the cascade (outer pose loop, inner winch loop) and the composite (sag-aware) law; and the registry
of the controllers a scenario can name (`registry`)."""
