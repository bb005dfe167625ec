set terminal pngcairo size 900,600 font 'Sans,10'
set output 'fig6.png'
set datafile separator ','
set key top left
set grid
set title 'Fig. 6: |S| against |R|, SISO CSTR (RebuildRuleSet)'
set xlabel '|R| (incremental rules)'
set ylabel '|S|'
plot 'fig6.csv' using 1:2 with linespoints pt 7 title 'tau outputs mode (all patterns)', '' using 1:3 with linespoints pt 5 title 'tau joint mode', '' using 5:4 with linespoints pt 9 title 'largest control pattern (|R| of that pattern on x)'
