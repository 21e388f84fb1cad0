# Single Inspire hand (12-DoF simulated, independent joint servos).
name: inspire
hands: [right]
actuation: independent   # independent (12 servos) | coupled (6 actuators + mimic equalities)
