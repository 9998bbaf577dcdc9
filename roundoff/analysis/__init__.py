"""Reading a results table: columns, groups, quantiles (``table``) and the recommendation
drawn from it (``recommend``): scores, ties within noise, the cheapest accurate method."""
