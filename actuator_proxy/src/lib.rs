//! actuator_proxy (see README).
