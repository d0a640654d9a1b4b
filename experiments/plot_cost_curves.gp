# The cost curves of bench_cost_curves (docs/performance.md): for each swept dimension, time per
# learning step and per rollout (top, log-log) and the achieved GFLOP/s, nominal (dotted: K dense
# passes per MC-dropout expectation) and executed (solid: what the code multiplies, the rate that
# compares with a GEMM), with the GEMM ceiling measured in the same run (bottom).
#   gnuplot -e "data='runs/cost_curves.csv'; out='docs/results/cost_curves.png'" experiments/plot_cost_curves.gp
if (!exists("data")) data = "runs/cost_curves.csv"
if (!exists("out")) out = "runs/cost_curves.png"
set datafile separator ","
set terminal pngcairo size 1800,760 enhanced font "sans,10"
set output out
ceiling = real(system("awk -F, 'NR == 2 {print $16}' " . data))
dims = "particles value_hidden batch horizon ensemble"
names = "\"K (particles)\" \"V hidden width\" \"N (start states)\" \"H (fixed horizon)\" \"E (f ensemble; 1 = dropout)\""
pick(d, c) = (strcol(1) eq d) ? column(c) : NaN
set multiplot layout 2,5 title sprintf("V-learning step cost, CartPole-v1, one thread (GEMM ceiling %.0f GFLOP/s)", ceiling)
set grid
set logscale xy
set key top left
do for [i=1:5] {
  d = word(dims, i)
  set title word(names, i)
  set xlabel word(names, i)
  set ylabel "ms per call"
  plot data every ::1 using (pick(d, 2)):(pick(d, 8)) with linespoints lw 2 pt 7 title "learning step", \
       data every ::1 using (pick(d, 2)):(pick(d, 11)) with linespoints lw 2 pt 5 title "rollout"
}
unset logscale y
set yrange [0:*]
set key top left font ",8"
do for [i=1:5] {
  d = word(dims, i)
  set title word(names, i)
  set xlabel word(names, i)
  set ylabel "GFLOP/s"
  plot data every ::1 using (pick(d, 2)):(pick(d, 10)) with linespoints lw 1 dt 3 pt 6 lc 1 title "learning step, nominal", \
       data every ::1 using (pick(d, 2)):(pick(d, 13)) with linespoints lw 1 dt 3 pt 4 lc 2 title "rollout, nominal", \
       data every ::1 using (pick(d, 2)):(pick(d, 18)) with linespoints lw 2 pt 7 lc 1 title "learning step, executed", \
       data every ::1 using (pick(d, 2)):(pick(d, 20)) with linespoints lw 2 pt 5 lc 2 title "rollout, executed", \
       ceiling with lines dt 2 lw 2 lc rgb "black" title "GEMM ceiling"
}
unset multiplot
