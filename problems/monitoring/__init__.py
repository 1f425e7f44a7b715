"""The UGV + multi-UAV monitoring mission of the paper, on the ``ptr`` core.

One module per job: UAV parameters (:mod:`.uav`), reachable sets from the
Lyapunov SDP (:mod:`.reachable`, Sec. III), UAV recovery (:mod:`.recovery`,
eqs. 27-28), UAV launch (:mod:`.launch`, eq. 29), and the paper's Fig. 2
(:mod:`.figure2`).
"""
