set terminal pngcairo size 1000,500 font 'Sans,10'
set output 'fig10.png'
set datafile separator ','
set key outside right
set grid
set title 'Fig. 10: one-step prediction of x_D at x_F = 0.2, rules built at x_F = 0.3'
set xlabel 't [min]'
set ylabel 'x_D [mol/mol]'
plot 'fig10.csv' using 1:2 with lines lw 2 lc rgb 'black' title 'plant', '' using 1:3 with points pt 7 ps 0.5 lc rgb '#1f77b4' title 'fractal S (Predict)', '' using 1:4 with points pt 5 ps 0.5 lc rgb '#2ca02c' title 'raw R1 (Predict)'
