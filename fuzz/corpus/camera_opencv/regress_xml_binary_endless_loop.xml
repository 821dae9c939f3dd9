<?xml version="1.0"?>
<opencv_storage>
<a type_id="binary">ICAgICAgICAgICAgICAgICAgICAgICAg</a>
</opencv_storage>
