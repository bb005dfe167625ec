set terminal pngcairo size 1000,600 font 'Sans,10'
set output 'fig13.png'
set datafile separator ','
set key outside right
set grid
set multiplot layout 2,1 title "Fig. 13: column SISO, x_F 0.3 -> 0.2, set point 0.998 -> 0.9975 at 150 min"
set xlabel 't [min]'
set ylabel 'x_D [mol/mol]'
plot 'fig13.csv' using 1:2 with lines dt 2 lc rgb 'black' title 'set point', '' using 1:3 with lines lw 2 lc rgb '#1f77b4' title "fractal NMPC", '' using 1:4 with lines lw 2 lc rgb '#9467bd' title "physical-model NMPC"
set ylabel 'L [gmol/min]'
plot 'fig13.csv' using 1:5 with steps lw 1.5 lc rgb '#1f77b4' title "fractal NMPC", 'fig13.csv' using 1:6 with steps lw 1.5 lc rgb '#9467bd' title "physical-model NMPC"
unset multiplot
