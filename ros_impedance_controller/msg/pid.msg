string joint_name
float32 p_value
float32 i_value
float32 d_value
