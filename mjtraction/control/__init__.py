"""The controllers and what they see: drive and brake laws (:mod:`.laws`), slip controllers
(:mod:`.slipcontrol`: TCS, ABS, SMC, extremum seeking), model-predictive control (:mod:`.mpc`
on :mod:`.conic`), the slip observer (:mod:`.observer`), the vehicle-speed estimator
(:mod:`.estimator`) and the sensors and actuator between a law and the plant (:mod:`.devices`)."""
