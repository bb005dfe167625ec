set terminal pngcairo size 1000,450 font 'Sans,10'
set output 'table3.png'
$d << EOD
0 "SISO CSTR" 0.438486 0.119732 0.005794 0.051681
1 "MIMO CSTR" 0.707012 0.368518 0.012299 0.849703
2 "column SISO" 0.191854 0.02235 0.004952 0.015218
3 "column MIMO" 0.355108 0.16874 0.006611 0.453287
EOD
set multiplot layout 1,2 title 'Table 3: memory and CPU time per move, R (raw) vs S (fractal)'
set style data histogram
set style histogram cluster gap 1
set style fill solid 0.7
set logscale y
set grid y
set xtics rotate by -20
set ylabel 'memory [MB]'
plot $d using 3:xtic(2) title 'R', '' using 4 title 'S'
set ylabel 'CPU per move [s]'
plot $d using 5:xtic(2) title 'R', '' using 6 title 'S'
unset multiplot
