<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000">
	<ExternalLoads name="grf_walk">
		<objects>
			<ExternalForce name="Right_GRF">
				
				<applied_to_body>calcn_r</applied_to_body>
				
				<force_expressed_in_body>ground</force_expressed_in_body>
				
				<point_expressed_in_body>ground</point_expressed_in_body>
				
				<force_identifier>ground_force_r_v</force_identifier>
				
				<point_identifier>ground_force_r_p</point_identifier>
				
				<torque_identifier>ground_torque_r_</torque_identifier>
			</ExternalForce>
			<ExternalForce name="Left_GRF">
				<applied_to_body>calcn_l</applied_to_body>
				<force_expressed_in_body>ground</force_expressed_in_body>
				<point_expressed_in_body>ground</point_expressed_in_body>
				<force_identifier>ground_force_l_v</force_identifier>
				<point_identifier>ground_force_l_p</point_identifier>
				<torque_identifier>ground_torque_l_</torque_identifier>
			</ExternalForce>
		</objects>
		<groups />
		
        <datafile>grf.mot</datafile>
		
        <external_loads_model_kinematics_file />
		
		<lowpass_cutoff_frequency_for_load_kinematics>6</lowpass_cutoff_frequency_for_load_kinematics>
	</ExternalLoads>
</OpenSimDocument>
