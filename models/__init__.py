"""Physics of mcsynth: CoM paths, single-contact dynamics, the Multi-Contact
Matrix, contacts and their cones. Pure functions of numbers; the smooth parts
also accept CasADi symbols. No solver imports here."""
