# Published values that the reproduction is checked against (rule `check`,
# `python -m coal.study.check`). Each entry: the value, where it is published, and the
# allowed relative difference |reproduced - value| / value. No tolerance may be
# looser than 0.02 (coal.study.tables.MAX_TOLERANCE refuses it).
#
# Table I of Fele, Maestre & Camacho, "Coalitional control: a bottom-up
# approach", ACC 2015 (doi:10.1109/ACC.2015.7171966): accumulated costs of the
# simulations of Fig. 1, printed with three significant digits (x 10^4). The
# paper publishes no CIR numbers (footnote: CIR coincides with COO).
#
# Tolerance 0.005 (0.5%) for every entry: the largest error of the calibrated
# reproduction is 0.40% (COO(a)); three printed digits already carry a rounding
# uncertainty of up to 0.36% (1.40 stands for [1.395, 1.405)), so a tighter
# tolerance would test the printing, not the replication. See README, "Table I".
table1:
  CEN:
    value: 1.40e+4
    source: "Table I, ACC 2015"
    tolerance: 0.005
  DEC:
    value: 4.68e+4
    source: "Table I, ACC 2015"
    tolerance: 0.005
  COO(a):
    value: 1.51e+4
    source: "Table I, ACC 2015"
    tolerance: 0.005
  COO(b):
    value: 1.46e+4
    source: "Table I, ACC 2015"
    tolerance: 0.005
