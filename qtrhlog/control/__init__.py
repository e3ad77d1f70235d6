"""Linear and Lyapunov analysis of the thesis's attitude and position loops (chapter 5, section 3.1).

Pure numerics (numpy, scipy.signal, scipy.optimize); no plotting and no other qtrhlog stage.

Modules: :mod:`.linear` (eqs. 3.10-3.11 with actuator lag; PD eq. 5.3 and acceleration feedback
eq. 5.7 closed loops; root locus, pole maps, dominant-pole surfaces, the equal-real-part curve, the
optimal dominant pole), :mod:`.discrete` (the ZOH model of eq. 3.13, corrected, against
``scipy.signal.cont2discrete`` and the continuous step response), :mod:`.state_space` (eq. 5.24
eigenvalues; the QTRH one-axis regulator eq. 5.38 and its stable ``d_l`` interval; the linearised
position loop of eqs. 5.28/5.34), :mod:`.lyapunov` (the Lyapunov law eq. 5.13, corrected, simulated
with ``dL/dt`` checked), :mod:`.qtrh` (eq. 5.33, corrected, and the cost of tilting the rotors).
"""
