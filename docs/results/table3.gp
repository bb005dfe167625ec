set terminal pngcairo size 1000,450 font 'Sans,10'
set output 'table3.png'
$d << EOD
0 "SISO CSTR" 0.435534 0.094415 0.005832 0.009515
1 "MIMO CSTR" 0.706892 0.263548 0.008062 0.19072
2 "column SISO" 0.191782 0.01976 0.003512 0.008511
3 "column MIMO" 0.354988 0.158918 0.005641 0.021229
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
