# Return and horizon curves per strategy from an aggregate.csv (compare_agents, paper_cartpole).
#   gnuplot -e "dir='runs/compare_dynaq_CartPole-v1'" experiments/plot_returns.gp
# Bands are 95% CIs across seeds. Strategies are read from the file.
if (!exists("dir")) dir = "runs/compare"
# Figures go to outdir (the mains pass a temporary folder and rename the PNGs into dir).
if (!exists("outdir")) outdir = dir
data = dir . "/aggregate.csv"
set datafile separator ","
set datafile missing "nan"
set terminal pngcairo size 900,600 enhanced font "sans,11"
set grid
set key bottom right
set xlabel "episode"
set style fill transparent solid 0.15 noborder
strategies = system("tail -n +2 " . data . " | cut -d, -f1 | uniq | tr '\\n' ' '")
pick(s, c) = (strcol(1) eq s) ? column(c) : NaN
lo(s, c, w) = (strcol(1) eq s) ? column(c) - (valid(w) ? column(w) : 0) : NaN
hi(s, c, w) = (strcol(1) eq s) ? column(c) + (valid(w) ? column(w) : 0) : NaN

set output outdir . "/returns.png"
set title "Average return per strategy"
set ylabel "return"
plot for [i=1:words(strategies)] data every ::1 using 2:(lo(word(strategies,i),4,5)):(hi(word(strategies,i),4,5)) \
       with filledcurves lc i notitle, \
     for [i=1:words(strategies)] data every ::1 using 2:(pick(word(strategies,i),4)) with lines lw 2 lc i \
       title word(strategies,i)

# Horizons exist only once learning has started; gnuplot refuses a plot with no valid point.
valid_horizons = system("awk -F, 'NR > 1 && $7 != \"nan\"' " . data . " | wc -l") + 0
set output outdir . "/horizons.png"
set title "Mean rollout horizon per strategy"
set ylabel "horizon"
set key top right
if (valid_horizons == 0) { set label 1 "no learning step yet" at graph 0.4, graph 0.5; set yrange [0:1]; plot NaN notitle } else { plot for [i=1:words(strategies)] data every ::1 using 2:(pick(word(strategies,i),7)) with lines lw 2 lc i \
       title word(strategies,i) }
